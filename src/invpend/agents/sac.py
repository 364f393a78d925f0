"""SAC (Haarnoja, Zhou, Abbeel and Levine, "Soft actor-critic", ICML 2018; with automatic entropy tuning as in
Haarnoja et al., "Soft actor-critic algorithms and applications", 2018): a tanh-squashed Gaussian actor that
maximises reward plus alpha times its entropy, twin critics with the smaller target value, and alpha tuned by
gradient descent so that the policy's entropy approaches ``target_entropy``. As in Stable-Baselines3 the targets
are the critics' alone, the actor is updated after the critics, and log std is clipped to [-20, 2].

It explores by sampling its own policy; its deterministic policy is the squashed mean, ``tanh(mean(obs))``.
"""

from __future__ import annotations

from typing import NamedTuple

import optax

from invpend._jax import jax, jnp
from invpend.agents.actor_critic import (
    critic_network,
    init_critics,
    optimiser,
    q_values,
    regress_critics,
    soft_update_where,
    td_target,
)
from invpend.agents.config import SACConfig
from invpend.agents.interface import Agent
from invpend.agents.networks import POLICY_OUTPUT, Critic, GaussianActor
from invpend.agents.replay import Transitions

__all__ = ["AGENT", "SACConfig", "SACState", "networks", "update"]

LOG_STD_RANGE = (-20.0, 2.0)
"""The clip of the actor's log standard deviation (Stable-Baselines3's)."""


class Nets(NamedTuple):
    actor: GaussianActor
    critic: Critic


def networks(cfg: SACConfig, force_limit: float | None = None) -> Nets:
    return Nets(GaussianActor(tuple(cfg.hidden), cfg.init), critic_network(cfg, force_limit))


class SACState(NamedTuple):
    actor: dict
    critic: dict  # stacked along a leading axis of length n_critics
    critic_target: dict
    log_alpha: jax.Array
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    alpha_opt: optax.OptState
    updates: jax.Array


def _alpha_optimiser(cfg: SACConfig):
    return optax.adam(cfg.actor_lr)


def init(cfg: SACConfig, key) -> SACState:
    nets = networks(cfg, 1.0)
    k_actor, k_critic = jax.random.split(key)
    actor = nets.actor.init(k_actor, jnp.zeros((1, cfg.obs_dim), jnp.float32))
    critic = init_critics(cfg, nets.critic, k_critic)
    log_alpha = jnp.log(jnp.float32(cfg.entropy_coefficient))
    return SACState(actor, critic, critic, log_alpha, optimiser(cfg, cfg.actor_lr).init(actor),
                    optimiser(cfg, cfg.critic_lr, stacked=True).init(critic), _alpha_optimiser(cfg).init(log_alpha),
                    jnp.int32(0))


def sample(nets: Nets, actor_params, obs, key):
    """Actions ``tanh(mean + std * eps)`` for a batch of observations and their log-probabilities (with the
    tanh's change of variables): ((batch, 1), (batch,))."""
    mean, log_std = nets.actor.apply(actor_params, obs)
    log_std = jnp.clip(log_std, *LOG_STD_RANGE)
    eps = jax.random.normal(key, mean.shape, jnp.float32)
    pre = mean + jnp.exp(log_std) * eps
    action = jnp.tanh(pre)
    gaussian = -0.5 * eps**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    log_prob = jnp.sum(gaussian - jnp.log(1.0 - action**2 + 1e-6), axis=-1)
    return action, log_prob


def act(cfg: SACConfig, nets: Nets, state: SACState, explore, obs, key, period: float):
    action, _ = sample(nets, state.actor, obs[None, :], key)
    return action[0], explore


def policy(state: SACState) -> dict:
    """The squashed mean as an :func:`~invpend.agents.interface.policy_network`'s parameters: the last layer's
    first column."""
    params = dict(state.actor["params"])
    last = params[POLICY_OUTPUT]
    params[POLICY_OUTPUT] = {"kernel": last["kernel"][:, :1], "bias": last["bias"][:1]}
    return {"params": params}


def update(cfg: SACConfig, nets: Nets, state: SACState, batch: Transitions, key):
    """One update of the critics, then the actor, then alpha, then the critics' soft targets.

    :return: (new state, metrics dict with critic_loss, actor_loss, q_mean and alpha, the entropy temperature
        the update used)
    """
    k_next, k_actor = jax.random.split(key)
    alpha = jnp.exp(state.log_alpha)
    next_action, next_log_prob = sample(nets, state.actor, batch.next_obs, k_next)
    q_next = jnp.min(q_values(nets.critic, state.critic_target, batch.next_obs, next_action), axis=0)
    y = jax.lax.stop_gradient(td_target(cfg, batch, q_next - alpha * next_log_prob))
    critic, critic_opt, c_loss, q = regress_critics(cfg, nets.critic, state.critic, state.critic_opt, batch.obs,
                                                    batch.action, y)

    def actor_loss(params):
        action, log_prob = sample(nets, params, batch.obs, k_actor)
        q_new = jnp.min(q_values(nets.critic, critic, batch.obs, action), axis=0)
        return jnp.mean(alpha * log_prob - q_new), log_prob

    (a_loss, log_prob), grads = jax.value_and_grad(actor_loss, has_aux=True)(state.actor)
    updates, actor_opt = optimiser(cfg, cfg.actor_lr).update(grads, state.actor_opt, state.actor)
    actor = optax.apply_updates(state.actor, updates)

    entropy_gap = jax.lax.stop_gradient(log_prob + cfg.target_entropy)
    alpha_grad = jax.grad(lambda la: -jnp.mean(la * entropy_gap))(state.log_alpha)
    alpha_updates, alpha_opt = _alpha_optimiser(cfg).update(alpha_grad, state.alpha_opt, state.log_alpha)
    log_alpha = optax.apply_updates(state.log_alpha, alpha_updates)

    n = state.updates + 1
    target = soft_update_where((n % cfg.target_update_every) == 0, state.critic_target, critic, cfg.tau)
    new = SACState(actor, critic, target, log_alpha, actor_opt, critic_opt, alpha_opt, n)
    return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q), "alpha": alpha}


def q0(nets: Nets, state: SACState, obs0):
    obs = obs0[None, :]
    mean, _ = nets.actor.apply(state.actor, obs)
    return jnp.min(q_values(nets.critic, state.critic, obs, jnp.tanh(mean)))[()]


AGENT = Agent(networks=networks, init=init, exploration=lambda cfg, force_limit: (), episode_start=lambda e: e,
              act=act, update=update, policy=policy, q0=q0, metrics=("critic_loss", "actor_loss", "q_mean", "alpha"))
