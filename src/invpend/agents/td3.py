"""TD3 (Fujimoto, van Hoof and Meger, "Addressing function approximation error in actor-critic methods", ICML
2018): DDPG with twin critics and the smaller of their target values, target-policy smoothing, and the actor
and the target networks updated only every ``policy_delay`` (2) critic updates.

The first two are the improved DDPG's changes (:mod:`invpend.agents.ddpg`), whose steps this module reuses;
what is TD3's own is the delay, in :func:`update`. Its exploration is Gaussian noise of 0.1 (the paper's).
"""

from __future__ import annotations

from invpend._jax import jax, jnp
from invpend.agents import ddpg
from invpend.agents.config import TD3Config
from invpend.agents.replay import Transitions

__all__ = ["AGENT", "TD3Config", "update"]


def update(cfg: TD3Config, nets: ddpg.Nets, state: ddpg.AgentState, batch: Transitions, key):
    """One critic update; every ``policy_delay``-th also updates the actor and then both targets.

    :return: (new state, metrics dict with critic_loss, actor_loss (0 when the actor waits), q_mean)
    """
    state, c_loss, q = ddpg.critic_step(cfg, nets, state, batch, key)
    state = state._replace(updates=state.updates + 1)

    def delayed(s):
        s, a_loss = ddpg.actor_step(cfg, nets, s, batch)
        return ddpg.target_step(cfg, s, True), a_loss

    def wait(s):
        return s, jnp.float32(0.0)

    state, a_loss = jax.lax.cond(state.updates % cfg.policy_delay == 0, delayed, wait, state)
    return state, {"critic_loss": c_loss, "actor_loss": a_loss, "q_mean": jnp.mean(q)}


AGENT = ddpg.AGENT._replace(update=update)
