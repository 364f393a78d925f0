"""DDPG (Lillicrap et al., "Continuous control with deep reinforcement learning", ICLR 2016) and the
paper's improved DDPG (Hu et al. 2023, section 3): twin critics with the min target (Eq. 18),
target-policy smoothing (Eq. 19) and the recursive small experience pool (:mod:`invpend.agents.replay`).
The first two are TD3's (Fujimoto et al., "Addressing function approximation error in actor-critic
methods", ICML 2018); each change can be switched off on its own for the four-way ablation.

Everything here is a pure function of arrays, so one update can sit inside the compiled episode.
"""

from __future__ import annotations

import math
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
from invpend.agents.config import AgentConfig, DDPGConfig, DeterministicConfig, ImprovedDDPGConfig
from invpend.agents.interface import Agent, policy_network
from invpend.agents.networks import Actor, Critic
from invpend.agents.replay import Transitions

__all__ = ["AGENT", "AgentState", "DDPGConfig", "DeterministicConfig", "Exploration", "ImprovedDDPGConfig", "Nets",
           "act", "agent_init", "critic_target", "episode_q0", "exploration", "networks", "update"]


class Nets(NamedTuple):
    actor: Actor
    critic: Critic


def networks(cfg: AgentConfig, force_limit: float | None = None) -> Nets:
    """The actor and the critic of ``cfg``; ``force_limit`` as :func:`~invpend.agents.actor_critic.critic_network`."""
    return Nets(policy_network(cfg), critic_network(cfg, force_limit))


class AgentState(NamedTuple):
    actor: dict
    critic: dict  # parameters stacked along a leading axis of length n_critics
    actor_target: dict
    critic_target: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    updates: jax.Array  # gradient updates so far


def agent_init(cfg: AgentConfig, key) -> AgentState:
    nets = networks(cfg, 1.0)  # the action scale does not shape the parameters
    k_actor, k_critic = jax.random.split(key)
    actor = nets.actor.init(k_actor, jnp.zeros((1, cfg.obs_dim), jnp.float32))
    critic = init_critics(cfg, nets.critic, k_critic)
    opt_a, opt_c = optimiser(cfg, cfg.actor_lr), optimiser(cfg, cfg.critic_lr, stacked=True)
    return AgentState(actor, critic, actor, critic, opt_a.init(actor), opt_c.init(critic), jnp.int32(0))


class Exploration(NamedTuple):
    """The exploration noise's state, in normalised action units."""

    noise: jax.Array
    """The OU process's value (unused by Gaussian noise)."""
    sigma: jax.Array
    """The current noise scale, which decays by ``sigma_decay`` each step."""


def exploration(cfg: DeterministicConfig, force_limit: float) -> Exploration:
    sigma = cfg.ou_sigma / force_limit if cfg.noise == "ou" else cfg.gaussian_sigma
    return Exploration(jnp.float32(0.0), jnp.float32(sigma))


def episode_start(explore: Exploration) -> Exploration:
    return explore._replace(noise=jnp.float32(0.0))


def act(cfg: DeterministicConfig, nets: Nets, state: AgentState, explore: Exploration, obs, key, period: float):
    """The actor's action plus OU noise (Euler-Maruyama at the control period ``period``, as the MathWorks example)
    or Gaussian noise, clipped to [-1, 1]."""
    a = nets.actor.apply(state.actor, obs[None, :])[0]
    eps = jax.random.normal(key, (1,), jnp.float32)
    if cfg.noise == "ou":
        noise = explore.noise + cfg.ou_theta * (0.0 - explore.noise) * period \
            + explore.sigma * math.sqrt(period) * eps[0]
        kick = noise
    else:
        noise = explore.noise
        kick = explore.sigma * eps[0]
    action = jnp.clip(a + kick, -1.0, 1.0).astype(jnp.float32)
    return action, Exploration(noise, explore.sigma * (1.0 - cfg.sigma_decay))


def critic_target(cfg: DeterministicConfig, nets: Nets, state: AgentState, batch: Transitions, key):
    """y = r + gamma (1 - terminal) min_i Q'_i(s', a'), a' = clip(mu'(s') + eps, -1, 1), with
    eps ~ clip(N(0, sigma~), -c, c) under target smoothing and eps = 0 otherwise (Eqs. 14, 18, 19)."""
    next_action = nets.actor.apply(state.actor_target, batch.next_obs)
    if cfg.target_smoothing:
        eps = jnp.clip(cfg.smoothing_sigma * jax.random.normal(key, next_action.shape, jnp.float32),
                       -cfg.smoothing_clip, cfg.smoothing_clip)
        next_action = jnp.clip(next_action + eps, -1.0, 1.0)
    return td_target(cfg, batch, jnp.min(q_values(nets.critic, state.critic_target, batch.next_obs, next_action),
                                         axis=0))


def critic_step(cfg: DeterministicConfig, nets: Nets, state: AgentState, batch: Transitions, key):
    """The critics' step towards :func:`critic_target`: (state, critic loss, Q before the step)."""
    y = jax.lax.stop_gradient(critic_target(cfg, nets, state, batch, key))
    critic, critic_opt, loss, q = regress_critics(cfg, nets.critic, state.critic, state.critic_opt, batch.obs,
                                                  batch.action, y)
    return state._replace(critic=critic, critic_opt=critic_opt), loss, q


def actor_step(cfg: AgentConfig, nets: Nets, state: AgentState, batch: Transitions):
    """The actor's step up the first critic's gradient (the deterministic policy gradient): (state, actor loss)."""

    def loss(params):
        action = nets.actor.apply(params, batch.obs)
        first = jax.tree_util.tree_map(lambda p: p[0], state.critic)
        return -jnp.mean(nets.critic.apply(first, batch.obs, action))

    value, grads = jax.value_and_grad(loss)(state.actor)
    updates, actor_opt = optimiser(cfg, cfg.actor_lr).update(grads, state.actor_opt, state.actor)
    return state._replace(actor=optax.apply_updates(state.actor, updates), actor_opt=actor_opt), value


def target_step(cfg: AgentConfig, state: AgentState, due) -> AgentState:
    """The soft update of both targets where ``due``, else the targets as they are."""
    return state._replace(actor_target=soft_update_where(due, state.actor_target, state.actor, cfg.tau),
                          critic_target=soft_update_where(due, state.critic_target, state.critic, cfg.tau))


def update(cfg: DDPGConfig, nets: Nets, state: AgentState, batch: Transitions, key):
    """One gradient update of the critic(s) and the actor, then the soft target update (every
    ``target_update_every`` updates).

    :return: (new state, metrics dict with critic_loss, actor_loss, q_mean)
    """
    state, c_loss, q = critic_step(cfg, nets, state, batch, key)
    state, a_loss = actor_step(cfg, nets, state, batch)
    state = state._replace(updates=state.updates + 1)
    state = target_step(cfg, state, (state.updates % cfg.target_update_every) == 0)
    return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}


def episode_q0(nets: Nets, state: AgentState, obs0):
    """Episode Q0: the critics' (smallest) value at the initial observation and the actor's action there."""
    obs = obs0[None, :]
    return jnp.min(q_values(nets.critic, state.critic, obs, nets.actor.apply(state.actor, obs)))[()]


AGENT = Agent(networks=networks, init=agent_init, exploration=exploration, episode_start=episode_start, act=act,
              update=update, policy=lambda state: state.actor, q0=episode_q0)
