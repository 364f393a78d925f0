"""What an agent is to the rest of invpend: a handful of pure functions of arrays (:class:`Agent`).

The compiled episode (:mod:`invpend.training`) acts, stores and samples the same way for every agent and calls
these functions at the points where agents differ. Whatever an agent learns, its deterministic policy has one
shape, the :class:`~invpend.agents.networks.Actor`'s: ``obs -> relu -> relu -> tanh``. The policy file, the
validation suite, the success check and the ONNX and C export therefore take every agent's policy alike.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from invpend.agents.config import AgentConfig
from invpend.agents.networks import Actor

__all__ = ["Agent", "policy_network"]


class Agent(NamedTuple):
    """One agent. ``cfg`` is its :class:`~invpend.agents.config.AgentConfig`, ``nets`` what :attr:`networks`
    gives, ``state`` its learnable state (a pytree with an ``updates`` counter), ``explore`` the state of its
    exploration (a pytree, possibly empty), ``obs`` one observation."""

    networks: Callable[..., Any]
    """``(cfg, force_limit) -> nets``: its flax modules; the force limit scales a critic that takes newtons."""
    init: Callable[..., Any]
    """``(cfg, key) -> state``."""
    exploration: Callable[..., Any]
    """``(cfg, force_limit) -> explore`` at the start of a run."""
    episode_start: Callable[[Any], Any]
    """``explore -> explore`` at the start of each episode (an OU process restarts at zero)."""
    act: Callable[..., tuple[Any, Any]]
    """``(cfg, nets, state, explore, obs, key, period) -> (action (1,) in [-1, 1], explore)``: the exploring action,
    ``period`` the control period in s (a static float: a noise process in time, such as OU, steps by it)."""
    update: Callable[..., tuple[Any, dict]]
    """``(cfg, nets, state, batch, key) -> (state, metrics)``: one gradient update from a minibatch of
    :class:`~invpend.agents.replay.Transitions`; the metrics (scalars) must stay finite."""
    policy: Callable[[Any], dict]
    """``state -> params`` of the deterministic policy, an :func:`policy_network`'s parameters."""
    q0: Callable[..., Any]
    """``(nets, state, obs) -> value``: the critics' (smallest) value of the deterministic policy's action at
    ``obs``, Episode Q0."""
    metrics: tuple[str, ...] = ("critic_loss", "actor_loss", "q_mean")
    """The names of :attr:`update`'s metrics, in its order: each episode's progress row holds their means over the
    episode's updates (:data:`invpend.runs.progress.PROGRESS`)."""


def policy_network(cfg: AgentConfig) -> Actor:
    """The network of every agent's deterministic policy (:attr:`Agent.policy` gives its parameters)."""
    return Actor(tuple(cfg.hidden), cfg.init)
