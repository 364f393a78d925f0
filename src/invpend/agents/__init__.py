"""The agents, registered by name. Only names and defaults live here, so that the command line can list them
without loading JAX; :func:`get` imports an agent's module.

An agent is one module that defines ``AGENT``, an :class:`~invpend.agents.interface.Agent`: pure functions to
initialise it, act (exploring), update it from a minibatch, and give its deterministic policy. Its hyperparameters
are a frozen dataclass in :mod:`invpend.agents.config` (:func:`invpend.agents.config.hyperparameters`). Adding one is
that module, its dataclass, one entry in :data:`AGENTS` and its tests (``docs/architecture.md``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Registration:
    """Where an agent lives and how it is configured."""

    module: str
    """Its module under ``invpend.agents``, which defines ``AGENT``."""
    summary: str
    """One line for the command line's help and the report."""
    hyperparameters: str
    """The name of its hyperparameters' frozen dataclass in :mod:`invpend.agents.config`: the shared ones
    (:class:`~invpend.agents.config.AgentConfig`) and its own, with its defaults; one agent's alone, so that a
    configuration names its agent by its class."""


AGENTS = {
    "ddpg": Registration("ddpg", "DDPG (Lillicrap et al. 2016), the paper's baseline", "DDPGConfig"),
    "improved-ddpg": Registration(
        "ddpg", "the paper's improved DDPG: twin critics, target smoothing, small pool", "ImprovedDDPGConfig"),
    "td3": Registration(
        "td3", "TD3 (Fujimoto et al. 2018): twin critics, target smoothing, delayed actor and targets", "TD3Config"),
    "sac": Registration(
        "sac", "SAC (Haarnoja et al. 2018): squashed Gaussian actor, twin critics, automatic entropy tuning",
        "SACConfig"),
}
"""Every agent by name (``--agent``)."""

IMPROVEMENTS = {"twin_critics": "twin critics", "target_smoothing": "target smoothing", "small_pool": "small pool"}
"""The improved agent's three changes: the :class:`~invpend.agents.config.AgentConfig` switch of each and its
name in prose. DDPG has none of them, improved DDPG all three."""


def registration(name: str) -> Registration:
    """The registration of agent ``name``; :class:`~invpend.errors.InvalidValue` if there is none."""
    if name not in AGENTS:
        from invpend.errors import InvalidValue

        raise InvalidValue(f"unknown agent {name!r}; choose from {', '.join(AGENTS)}")
    return AGENTS[name]


def get(name: str):
    """The :class:`~invpend.agents.interface.Agent` registered as ``name``."""
    return importlib.import_module(f"invpend.agents.{registration(name).module}").AGENT
