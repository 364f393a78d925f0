"""A learned model of the plant for imagined transitions (*ours*, an option for every agent; the scheme of MBPO:
Janner, Fu, Zhang and Levine, "When to trust your model: model-based policy optimization", NeurIPS 2019).

An ensemble of ``model_ensemble`` MLPs learns the change of the observation over one control period from the
observation and the action, each member from its own minibatches of the main pool, one Adam step of each per
environment step that updates. A fraction ``model_fraction`` of every minibatch the agent learns from is then
imagined: from the pool's observations, the agent's exploring action, a member drawn at random for the next
observation, and the task's own reward and termination there. The reward and the track are the engineer's and
are known, as PILCO and PETS take them; only the dynamics are learnt. Rolled ``model_horizon`` steps before
the transition is taken, the imagined states reach beyond the pool.

The observation is the task's five features and the agent's past commands; the model predicts the features
(its input is all of it), and the commands follow from the action.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import flax.linen as nn
import optax

from invpend._jax import jax, jnp
from invpend.agents.config import AgentConfig
from invpend.agents.replay import Replay, Transitions, replay_sample
from invpend.envs.task import OBS_DIM, remember

__all__ = ["Dynamics", "ModelState", "fit", "imagine", "init", "predict"]

STATISTICS_RATE = 0.01
"""The rate of the exponential running mean of the inputs' and changes' statistics after the first hundred fits."""


class Dynamics(nn.Module):
    """(observation, action) -> the task features' change over one step: an MLP of SiLU layers."""

    hidden: tuple[int, ...]

    @nn.compact
    def __call__(self, obs, action):
        h = jnp.concatenate([obs, action], axis=-1).astype(jnp.float32)
        for width in self.hidden:
            h = nn.silu(nn.Dense(width, dtype=jnp.float32, param_dtype=jnp.float32)(h))
        return nn.Dense(OBS_DIM, dtype=jnp.float32, param_dtype=jnp.float32)(h)


class ModelState(NamedTuple):
    params: dict
    """Every member's parameters, stacked along a leading axis of length ``model_ensemble``."""
    opt: optax.OptState
    inputs: jax.Array
    """The mean and standard deviation of the inputs (observation and action) the members have been fitted on,
    shape (2, obs_dim + 1): the members see them standardised."""
    changes: jax.Array
    """The standard deviation of the features' changes, shape (OBS_DIM,): the members predict them in its units,
    so that the small changes of sin and cos weigh as much as those of the velocities."""
    fits: jax.Array
    """Steps taken so far."""


def _network(cfg: AgentConfig) -> Dynamics:
    return Dynamics(tuple(cfg.model_hidden))


def _optimiser(cfg: AgentConfig) -> optax.GradientTransformation:
    return optax.adam(cfg.model_lr)


def init(cfg: AgentConfig, key) -> ModelState | tuple:
    """The ensemble's starting state; an empty tuple without a model (``model_ensemble = 0``)."""
    if not cfg.model_ensemble:
        return ()
    net = _network(cfg)
    obs, action = jnp.zeros((1, cfg.obs_dim), jnp.float32), jnp.zeros((1, 1), jnp.float32)
    params = jax.vmap(lambda k: net.init(k, obs, action))(jax.random.split(key, cfg.model_ensemble))
    inputs = jnp.stack([jnp.zeros(cfg.obs_dim + 1, jnp.float32), jnp.ones(cfg.obs_dim + 1, jnp.float32)])
    return ModelState(params, _optimiser(cfg).init(params), inputs, jnp.ones(OBS_DIM, jnp.float32), jnp.int32(0))


def _standardised(state: ModelState, obs, action):
    x = (jnp.concatenate([obs, action], axis=-1) - state.inputs[0]) / state.inputs[1]
    return x[..., :-1], x[..., -1:]


def _features(obs, change):
    """The next features from the observation and their predicted change, (sin, cos) put back on the circle."""
    nxt = obs[..., :OBS_DIM] + change
    radius = jnp.sqrt(nxt[..., 0] ** 2 + nxt[..., 1] ** 2)[..., None]
    return jnp.concatenate([nxt[..., :2] / jnp.maximum(radius, 1e-6), nxt[..., 2:]], axis=-1)


def predict(cfg: AgentConfig, state: ModelState, obs, action):
    """Every member's next observation: shape (model_ensemble, batch, obs_dim)."""
    net = _network(cfg)
    x_obs, x_action = _standardised(state, obs, action)
    change = jax.vmap(lambda p: net.apply(p, x_obs, x_action))(state.params) * state.changes
    features = _features(obs[None], change)
    commands = jax.vmap(remember)(obs[:, OBS_DIM:], action)
    return jnp.concatenate([features, jnp.broadcast_to(commands, features.shape[:2] + commands.shape[1:])], axis=-1)


def fit(cfg: AgentConfig, state: ModelState, replay: Replay, key):
    """One Adam step of every member on its own minibatch of the main pool, on the squared error of the features'
    change in units of its spread; the spreads and the inputs' statistics first take in the minibatches (a
    running mean over the first hundred steps, then an exponential one).

    :return: (state, the mean of the squared errors before the step)
    """
    net = _network(cfg)
    keys = jax.random.split(key, cfg.model_ensemble)
    batches = jax.vmap(lambda k: replay_sample(replay, k, cfg.minibatch))(keys)
    target = batches.next_obs[..., :OBS_DIM] - batches.obs[..., :OBS_DIM]
    x = jnp.concatenate([batches.obs, batches.action], axis=-1)
    rate = jnp.maximum(1.0 / (state.fits + 1.0), STATISTICS_RATE)
    mean = state.inputs[0] + rate * (jnp.mean(x, axis=(0, 1)) - state.inputs[0])
    std = state.inputs[1] + rate * (jnp.std(x, axis=(0, 1)) + 1e-3 - state.inputs[1])
    changes = state.changes + rate * (jnp.std(target, axis=(0, 1)) + 1e-6 - state.changes)
    state = state._replace(inputs=jnp.stack([mean, std]), changes=changes)
    x_obs, x_action = _standardised(state, batches.obs, batches.action)

    def loss(params):
        change = jax.vmap(net.apply)(params, x_obs, x_action)
        return jnp.mean((change - target / changes) ** 2)

    value, grads = jax.value_and_grad(loss)(state.params)
    updates, opt = _optimiser(cfg).update(grads, state.opt, state.params)
    return state._replace(params=optax.apply_updates(state.params, updates), opt=opt, fits=state.fits + 1), value


def imagine(cfg: AgentConfig, state: ModelState, act: Callable, judge: Callable, obs, key) -> Transitions:
    """Imagined transitions from the real observations ``obs`` (batch, obs_dim).

    Each is rolled by the model for a depth drawn from 0 to ``model_horizon - 1`` steps, or fewer where it leaves
    the track first, and the transition at that depth is kept.

    :param act: ``(obs (batch, obs_dim), key) -> actions (batch, 1)``, the agent's exploring action
    :param judge: ``(next obs, action) -> (reward, terminated)``, the task's on an observation
        (:func:`invpend.envs.transition.observed_outcome`)
    """
    n = obs.shape[0]
    k_depth, k_roll = jax.random.split(key)

    def one(o, k):
        k_act, k_member = jax.random.split(k)
        action = act(o, k_act)
        member = jax.random.randint(k_member, (n,), 0, cfg.model_ensemble)
        nxt = jnp.take_along_axis(predict(cfg, state, o, action), member[None, :, None], axis=0)[0]
        reward, terminated = judge(nxt, action)
        tr = Transitions(o, action, reward.astype(jnp.float32), nxt, terminated.astype(jnp.float32))
        return nxt, tr

    _, steps = jax.lax.scan(one, obs, jax.random.split(k_roll, cfg.model_horizon))
    # a rollout that left the track ends there: its transition is the one that left, whatever depth was drawn
    ended = jnp.cumsum(steps.terminal, axis=0) - steps.terminal  # terminations before each step
    alive = jnp.sum(ended == 0, axis=0)  # steps up to and including the first that left
    depth = jnp.minimum(jax.random.randint(k_depth, (n,), 0, cfg.model_horizon), alive - 1)
    return jax.tree_util.tree_map(lambda a: jnp.take_along_axis(
        a, depth.reshape((1, n) + (1,) * (a.ndim - 2)), axis=0)[0], steps)
