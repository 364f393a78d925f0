"""DDPG (Lillicrap et al., "Continuous control with deep reinforcement learning", ICLR 2016) and the
paper's improved DDPG (Hu et al. 2023, section 3): twin critics with the min target (Eq. 18),
target-policy smoothing (Eq. 19) and the recursive small experience pool (:mod:`invpend.agents.replay`).
The first two are TD3's (Fujimoto et al., "Addressing function approximation error in actor-critic
methods", ICML 2018); each change can be switched off on its own for the four-way ablation.

Everything here is a pure function of arrays, so one update can sit inside the compiled episode.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import optax

from invpend._jax import jax, jnp
from invpend.agents import AGENTS, IMPROVEMENTS
from invpend.agents.networks import Actor, Critic
from invpend.agents.replay import (
    Replay,
    SmallPools,
    Transitions,
    pools_init,
    pools_sample,
    pools_size,
    replay_init,
    replay_sample,
)
from invpend.errors import InvalidValue
from invpend.task import OBS_DIM, TaskConfig

__all__ = ["AGENTS", "IMPROVEMENTS", "AgentConfig", "AgentState", "agent_init", "critic_target", "episode_q0",
           "hanging_value", "networks", "sample_minibatch", "update"]


@dataclass(frozen=True)
class AgentConfig:
    """Hyperparameters of both agents. Defaults: the paper's Table 2 and the MathWorks example."""

    twin_critics: bool = False
    """Improved DDPG change 1: two critics, the target uses the smaller target value (Eq. 18)."""
    target_smoothing: bool = False
    """Improved DDPG change 2: clipped Gaussian noise on the target action (Eq. 19)."""
    small_pool: bool = False
    """Improved DDPG change 3: the recursive small experience pool (section 3.1)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic(s) (Table 2)."""
    actor_lr: float = 5e-4
    """Adam learning rate of the actor (Table 2)."""
    grad_clip: float = 1.0
    """The gradient threshold (the example's GradientThreshold 1); how it applies is ``grad_clip_method``."""
    grad_clip_method: str = "per-parameter"
    """'per-parameter' (MATLAB's default GradientThresholdMethod "l2norm"): each weight matrix and each bias
    vector, of each critic on its own, is scaled down to L2 norm ``grad_clip`` if larger; 'global': the
    global norm of all gradients together (optax's ``clip_by_global_norm``, much stricter); 'none'."""
    l2_regularisation: float = 1e-4
    """L2 regularisation factor on the weights, biases excluded: ``l2 * W`` is added to each weight's
    gradient (MATLAB's default L2RegularizationFactor 1e-4). 0 switches it off."""
    init: str = "glorot"
    """Weight initialisation of every layer, biases zero: 'glorot' (uniform; MATLAB's default), 'lecun'
    (normal; flax's default) or 'torch' (PyTorch's layers' default range)."""
    critic_action: str = "newtons"
    """What the critic's action input is: 'newtons' (the force; the MathWorks example, whose actor ends in its
    scaling layer) or 'normalised' (the actor's output in [-1, 1])."""
    critic_action_bias: bool = False
    """Whether the critic's action path has a bias (the example: none; its bias learn rate is 0)."""
    critic_action_input: str = "second-layer"
    """Where the action enters the critic: 'second-layer' (the paper's separate action path, added before the
    second ReLU) or 'input' (concatenated with the observation: a plain MLP, as Stable-Baselines3's critic)."""
    discount: float = 0.995
    """gamma (Table 2; the MathWorks example used 0.99)."""
    tau: float = 1e-3
    """Soft target update: target <- tau * online + (1 - tau) * target (Table 2)."""
    minibatch: int = 128
    """Transitions per gradient update."""
    replay_capacity: int = 1_000_000
    """Main pool capacity (FIFO)."""
    learning_starts: int = 128
    """Gradient updates begin once the main pool holds this many transitions (one minibatch)."""
    random_steps: int = 0
    """The first this many environment steps take uniformly random actions in [-1, 1] instead of the
    actor's (*ours*, an option; TD3's "start timesteps"). 0: the actor acts from the first step."""
    update_every: int = 1
    """A gradient update every this many environment steps (*ours*: 1; Table 2's undefined
    "update interval 100" can be set here)."""
    target_update_every: int = 1
    """Soft target update every this many gradient updates (*ours*: 1; Table 2's undefined
    "target update frequency 10" can be set here)."""
    noise: str = "ou"
    """Exploration noise on the actor's normalised action: 'ou' (the example's) or 'gaussian'."""
    ou_sigma: float = 0.4
    """OU sigma in N, added to the force as the example adds it (0.4 N; divided by the plant's force limit
    for the normalised action)."""
    ou_theta: float = 0.15
    """OU mean attraction constant."""
    sigma_decay: float = 1e-5
    """sigma is multiplied by (1 - sigma_decay) every environment step."""
    gaussian_sigma: float = 0.1
    """Std of Gaussian exploration noise, normalised units (*ours*)."""
    smoothing_sigma: float = 0.2
    """Target-policy smoothing noise std, normalised units (*ours*)."""
    smoothing_clip: float = 0.5
    """Target-policy smoothing noise clip c, normalised units (*ours*)."""
    pool_splits: int = 10
    """n: small pools per episode."""
    pool_capacity: int = 100_000
    """Transitions the effective pool holds."""
    pool_fraction: float = 0.25
    """rho: fraction of each minibatch drawn from the effective pool."""
    pool_history: int = 100_000
    """Scores kept for the running median (a ring once full)."""
    terminal_value: float = 0.0
    """The value bootstrapped after the cart leaves the track. 0 (faithful): leaving is absorbing, and
    leaving within half a second beats never swinging up: the local optimum of ``docs/task.md``. *Ours*, an
    option: the value of hanging for ever, -0.1*5*pi^2/(1 - discount) (about -987 at 0.995), which
    makes leaving no better than never swinging up (:func:`hanging_value`)."""
    hidden: tuple[int, int] = (128, 200)
    """Widths of the two hidden layers of actor and critic (paper: 128, 200)."""
    past_commands: int = 0
    """*Ours*, an option: how many of the agent's own last commands (normalised, newest first) follow the five
    state features in its observation (:func:`invpend.task.agent_observation`). Under an action delay the
    commands still in flight are part of the plant's state, and a controller knows what it commanded. 0 (the
    paper's): the five features alone."""

    def __post_init__(self):
        for name, (ok, rule) in _RANGES.items():
            if not ok(getattr(self, name)):
                raise InvalidValue(f"{name} must be {rule}, got {getattr(self, name)!r}")
        for name, choices in _CHOICES.items():
            if getattr(self, name) not in choices:
                options = ", ".join(map(repr, choices))
                raise InvalidValue(f"{name} must be one of {options}, got {getattr(self, name)!r}")
        if self.minibatch > self.replay_capacity:
            raise InvalidValue("minibatch must not exceed replay_capacity")

    @property
    def obs_dim(self) -> int:
        """Length of the agent's observation."""
        return OBS_DIM + self.past_commands

    @property
    def n_critics(self) -> int:
        return 2 if self.twin_critics else 1

    @property
    def pool_draws(self) -> int:
        """Transitions of a minibatch drawn from the effective pool (0 without the small pool)."""
        return int(round(self.pool_fraction * self.minibatch)) if self.small_pool else 0

    @classmethod
    def for_agent(cls, agent: str, **overrides) -> AgentConfig:
        """'ddpg' (all three changes off) or 'improved-ddpg' (all on), then ``overrides``."""
        if agent not in AGENTS:
            raise InvalidValue(f"unknown agent {agent!r}; choose from {', '.join(AGENTS)}")
        on = agent == "improved-ddpg"
        base = dict.fromkeys(IMPROVEMENTS, on)
        base.update(overrides)
        return cls(**base)

    def replace(self, **changes) -> AgentConfig:
        return dataclasses.replace(self, **changes)


def _positive(v):
    return v > 0


def _non_negative(v):
    return v >= 0


_RANGES = {
    **{name: (_positive, "positive") for name in (
        "critic_lr", "actor_lr", "grad_clip", "minibatch", "replay_capacity", "update_every", "target_update_every",
        "pool_splits", "pool_capacity", "pool_history")},
    **{name: (_non_negative, ">= 0") for name in (
        "ou_sigma", "ou_theta", "sigma_decay", "gaussian_sigma", "smoothing_sigma", "smoothing_clip", "random_steps",
        "learning_starts", "l2_regularisation")},
    "past_commands": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "a whole number >= 0"),
    "discount": (lambda v: 0 <= v < 1, "in [0, 1)"),
    "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "pool_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "terminal_value": (math.isfinite, "finite"),
}
"""The allowed range of each numeric field of :class:`AgentConfig` (a predicate and its words)."""
_CHOICES = {"noise": ("ou", "gaussian"), "grad_clip_method": ("per-parameter", "global", "none"),
            "init": ("glorot", "lecun", "torch"), "critic_action": ("newtons", "normalised"),
            "critic_action_input": ("second-layer", "input")}


def hanging_value(discount: float, task=None) -> float:
    """The discounted value of hanging at rest for ever under the Eq. 20 reward."""
    task = task or TaskConfig()
    return -task.reward_scale * task.theta_weight * math.pi**2 / (1.0 - discount)


class Nets(NamedTuple):
    actor: Actor
    critic: Critic


def networks(cfg: AgentConfig, force_limit: float | None = None) -> Nets:
    """The actor and the critic of ``cfg``. ``force_limit`` (N) scales the critic's action input when it
    takes newtons (``critic_action = "newtons"``)."""
    if cfg.critic_action == "newtons" and force_limit is None:
        raise InvalidValue("a critic that takes the force in newtons needs the plant's force limit")
    scale = float(force_limit) if cfg.critic_action == "newtons" else 1.0
    hidden = tuple(cfg.hidden)
    return Nets(Actor(hidden, cfg.init),
                Critic(hidden, cfg.init, scale, cfg.critic_action_bias, cfg.critic_action_input == "input"))


class AgentState(NamedTuple):
    actor: dict
    critic: dict  # parameters stacked along a leading axis of length n_critics
    actor_target: dict
    critic_target: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    updates: jax.Array  # gradient updates so far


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


def _optimiser(cfg: AgentConfig, lr: float, stacked: bool) -> optax.GradientTransformation:
    parts = []
    if cfg.l2_regularisation > 0:  # added to the gradient before the threshold, as MATLAB does
        parts.append(optax.add_decayed_weights(cfg.l2_regularisation, mask=_weights_only))
    if cfg.grad_clip_method == "per-parameter":
        parts.append(clip_per_parameter(cfg.grad_clip, stacked))
    elif cfg.grad_clip_method == "global":
        parts.append(optax.clip_by_global_norm(cfg.grad_clip))
    return optax.chain(*parts, optax.adam(lr))


def optimisers(cfg: AgentConfig):
    """Adam for the actor and for the critics (whose parameters are stacked), with regularisation and clipping."""
    return _optimiser(cfg, cfg.actor_lr, stacked=False), _optimiser(cfg, cfg.critic_lr, stacked=True)


def agent_init(cfg: AgentConfig, key) -> AgentState:
    nets = networks(cfg, 1.0)  # the action scale does not shape the parameters
    k_actor, k_critic = jax.random.split(key)
    obs = jnp.zeros((1, cfg.obs_dim), jnp.float32)
    act = jnp.zeros((1, 1), jnp.float32)
    actor = nets.actor.init(k_actor, obs)
    critic = jax.vmap(lambda k: nets.critic.init(k, obs, act))(jax.random.split(k_critic, cfg.n_critics))
    opt_a, opt_c = optimisers(cfg)
    return AgentState(actor, critic, actor, critic, opt_a.init(actor), opt_c.init(critic), jnp.int32(0))


def q_values(nets: Nets, critic_params, obs, action):
    """Every critic's Q(obs, action): shape (n_critics, batch)."""
    return jax.vmap(lambda p: nets.critic.apply(p, obs, action))(critic_params)


def critic_target(cfg: AgentConfig, nets: Nets, state: AgentState, batch: Transitions, key):
    """y = r + gamma (1 - terminal) min_i Q'_i(s', a'), a' = clip(mu'(s') + eps, -1, 1), with
    eps ~ clip(N(0, sigma~), -c, c) under target smoothing and eps = 0 otherwise (Eqs. 14, 18, 19)."""
    next_action = nets.actor.apply(state.actor_target, batch.next_obs)
    if cfg.target_smoothing:
        eps = jnp.clip(cfg.smoothing_sigma * jax.random.normal(key, next_action.shape, jnp.float32),
                       -cfg.smoothing_clip, cfg.smoothing_clip)
        next_action = jnp.clip(next_action + eps, -1.0, 1.0)
    q_next = jnp.min(q_values(nets, state.critic_target, batch.next_obs, next_action), axis=0)
    after = (1.0 - batch.terminal) * q_next + batch.terminal * cfg.terminal_value
    return batch.reward + cfg.discount * after


def sample_minibatch(cfg: AgentConfig, replay: Replay, pools: SmallPools | None, key) -> Transitions:
    """A minibatch from the main pool, with ``pool_draws`` of it from the effective pool once that
    holds at least a minibatch."""
    k_main, k_pool = jax.random.split(key)
    main = replay_sample(replay, k_main, cfg.minibatch)
    if cfg.pool_draws == 0 or pools is None:
        return main
    extra = pools_sample(pools, k_pool, cfg.pool_draws)
    ready = pools_size(pools) >= cfg.minibatch
    keep = cfg.minibatch - cfg.pool_draws
    return jax.tree_util.tree_map(
        lambda m, e: jnp.concatenate([m[:keep], jnp.where(ready, e, m[keep:])]), main, extra
    )


def soft_update(target, online, tau):
    return jax.tree_util.tree_map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def update(cfg: AgentConfig, nets: Nets, state: AgentState, batch: Transitions, key):
    """One gradient update of the critic(s) and the actor, then the soft target update.

    :return: (new state, metrics dict with critic_loss, actor_loss, q_mean)
    """
    opt_a, opt_c = optimisers(cfg)
    y = jax.lax.stop_gradient(critic_target(cfg, nets, state, batch, key))

    def critic_loss(params):
        q = q_values(nets, params, batch.obs, batch.action)
        return jnp.sum(jnp.mean((q - y[None, :]) ** 2, axis=1)), q

    (c_loss, q), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(state.critic)
    c_updates, critic_opt = opt_c.update(c_grads, state.critic_opt, state.critic)
    critic = optax.apply_updates(state.critic, c_updates)

    def actor_loss(params):
        action = nets.actor.apply(params, batch.obs)
        first = jax.tree_util.tree_map(lambda p: p[0], critic)
        return -jnp.mean(nets.critic.apply(first, batch.obs, action))

    a_loss, a_grads = jax.value_and_grad(actor_loss)(state.actor)
    a_updates, actor_opt = opt_a.update(a_grads, state.actor_opt, state.actor)
    actor = optax.apply_updates(state.actor, a_updates)

    updates = state.updates + 1
    do_target = (updates % cfg.target_update_every) == 0
    pick = lambda new, old: jax.tree_util.tree_map(lambda n, o: jnp.where(do_target, n, o), new, old)  # noqa: E731
    actor_target = pick(soft_update(state.actor_target, actor, cfg.tau), state.actor_target)
    critic_target_params = pick(soft_update(state.critic_target, critic, cfg.tau), state.critic_target)
    new = AgentState(actor, critic, actor_target, critic_target_params, actor_opt, critic_opt, updates)
    return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}


def episode_q0(nets: Nets, state: AgentState, obs0):
    """Episode Q0: the critics' (smallest) value at the initial observation and the actor's action there."""
    obs = obs0[None, :]
    return jnp.min(q_values(nets, state.critic, obs, nets.actor.apply(state.actor, obs)))[()]


def init_pools(cfg: AgentConfig, episode_steps: int) -> SmallPools:
    slot = -(-episode_steps // cfg.pool_splits)
    if not cfg.small_pool:
        return pools_init(slot, slot, 1, cfg.obs_dim)  # a token pool: keeps the state's shape uniform
    return pools_init(cfg.pool_capacity, slot, cfg.pool_history, cfg.obs_dim)


def init_replay(cfg: AgentConfig) -> Replay:
    return replay_init(cfg.replay_capacity, cfg.obs_dim)
