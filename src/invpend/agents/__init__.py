"""The agents: DDPG and the paper's improved DDPG (:mod:`~invpend.agents.ddpg`), their networks and
experience pools. Only names live here, so that the command line can list them without loading JAX."""

AGENTS = ("ddpg", "improved-ddpg")
"""DDPG has none of :data:`IMPROVEMENTS`; improved DDPG has all three."""
IMPROVEMENTS = {"twin_critics": "twin critics", "target_smoothing": "target smoothing", "small_pool": "small pool"}
"""The improved agent's three changes: the :class:`~invpend.agents.ddpg.AgentConfig` switch of each and its
name in prose."""
