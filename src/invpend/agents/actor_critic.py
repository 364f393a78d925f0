"""What the actor-critic agents share: the critics (one or twin, their parameters stacked), their regression
onto a target, the optimisers with MATLAB's gradient threshold and L2 regularisation, and soft target updates."""

from __future__ import annotations

import optax

from invpend._jax import jax, jnp
from invpend.agents.config import AgentConfig
from invpend.agents.networks import Critic
from invpend.errors import InvalidValue

__all__ = ["clip_per_parameter", "critic_network", "init_critics", "optimiser", "q_values",
           "regress_critics", "soft_update", "soft_update_where", "td_target"]


def critic_network(cfg: AgentConfig, force_limit: float | None) -> Critic:
    """The critic of ``cfg``. ``force_limit`` (N) scales its action input when it takes newtons
    (``critic_action = "newtons"``)."""
    if cfg.critic_action == "newtons" and force_limit is None:
        raise InvalidValue("a critic that takes the force in newtons needs the plant's force limit")
    scale = float(force_limit) if cfg.critic_action == "newtons" else 1.0
    return Critic(tuple(cfg.hidden), cfg.init, scale, cfg.critic_action_bias, cfg.critic_action_input == "input",
                  cfg.critic_layer_norm)


def init_critics(cfg: AgentConfig, critic: Critic, key) -> dict:
    """``n_critics`` critics' parameters, stacked along a leading axis."""
    obs = jnp.zeros((1, cfg.obs_dim), jnp.float32)
    act = jnp.zeros((1, 1), jnp.float32)
    return jax.vmap(lambda k: critic.init(k, obs, act))(jax.random.split(key, cfg.n_critics))


def q_values(critic: Critic, critic_params, obs, action):
    """Every critic's Q(obs, action): shape (n_critics, batch)."""
    return jax.vmap(lambda p: critic.apply(p, obs, action))(critic_params)


def clip_per_parameter(threshold: float, stacked: bool = False) -> optax.GradientTransformation:
    """Scale each leaf's gradient down to L2 norm ``threshold`` if it is larger (MATLAB's "l2norm").

    :param stacked: the leaves stack several networks along their first axis (the twin critics): each
        network's slice is clipped on its own
    """

    def clip(g):
        axes = tuple(range(1, g.ndim)) if stacked else None
        norm = jnp.sqrt(jnp.sum(jnp.square(g), axis=axes, keepdims=stacked))
        return g * jnp.minimum(1.0, threshold / jnp.maximum(norm, 1e-12))

    def update(updates, state, params=None):
        return jax.tree_util.tree_map(clip, updates), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


def _weights_only(params):
    """True for the weight matrices (kernels), False for the biases: L2 regularisation spares biases."""
    return jax.tree_util.tree_map_with_path(lambda path, _: path[-1].key == "kernel", params)


def optimiser(cfg: AgentConfig, lr: float, stacked: bool = False) -> optax.GradientTransformation:
    """Adam at ``lr`` after ``cfg``'s L2 regularisation and gradient threshold; ``stacked`` for the critics."""
    parts = []
    if cfg.l2_regularisation > 0:  # added to the gradient before the threshold, as MATLAB does
        parts.append(optax.add_decayed_weights(cfg.l2_regularisation, mask=_weights_only))
    if cfg.grad_clip_method == "per-parameter":
        parts.append(clip_per_parameter(cfg.grad_clip, stacked))
    elif cfg.grad_clip_method == "global":
        parts.append(optax.clip_by_global_norm(cfg.grad_clip))
    return optax.chain(*parts, optax.adam(lr))


def regress_critics(cfg: AgentConfig, critic: Critic, params, opt_state, obs, action, y):
    """One Adam step of every critic towards the target ``y`` (the sum of their mean squared errors).

    :return: (params, opt_state, loss, Q of every critic before the step)
    """

    def loss(p):
        q = q_values(critic, p, obs, action)
        return jnp.sum(jnp.mean((q - y[None, :]) ** 2, axis=1)), q

    (value, q), grads = jax.value_and_grad(loss, has_aux=True)(params)
    updates, opt_state = optimiser(cfg, cfg.critic_lr, stacked=True).update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, value, q


def soft_update(target, online, tau):
    return jax.tree_util.tree_map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def soft_update_where(due, target, online, tau):
    """:func:`soft_update` where ``due`` (a traced bool), else ``target`` as it is."""
    return jax.tree_util.tree_map(lambda n, o: jnp.where(due, n, o), soft_update(target, online, tau), target)


def td_target(cfg: AgentConfig, batch, next_value):
    """y = r + gamma * (the next state's value, or ``terminal_value`` after leaving the track): truncation at the
    episode's end is not terminal, so it bootstraps ``next_value``. In an n-step minibatch r sums
    ``batch.horizon`` rewards and gamma^horizon discounts the value."""
    after = (1.0 - batch.terminal) * next_value + batch.terminal * cfg.terminal_value
    discount = cfg.discount if batch.horizon is None else cfg.discount ** batch.horizon.astype(jnp.float32)
    return batch.reward + discount * after
