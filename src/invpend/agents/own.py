"""Each agent's own hyperparameters beside the shared ones (:class:`~invpend.agents.config.AgentConfig`, whose
``own`` they are): frozen dataclasses, named by the agents' registrations (:data:`invpend.agents.AGENTS`) and found
by :func:`invpend.agents.hyperparameters`. They live below the shared configuration and the agents' modules, which
both read them, so that the configuration need not import an agent's module (and JAX) to know its hyperparameters;
each agent's module re-exports its own (``ddpg.DDPGConfig``). The contract in ``pyproject.toml`` keeps the order."""

from __future__ import annotations

import math
from dataclasses import dataclass

from invpend.agents.checks import check_fields, non_negative, positive, whole_at_least

__all__ = ["CriticsConfig", "DDPGConfig", "DeterministicConfig", "SACConfig", "TD3Config"]


@dataclass(frozen=True)
class CriticsConfig:
    """What an actor-critic agent's own hyperparameters hold of its critics: the base of DDPG's, TD3's and SAC's."""

    twin_critics: bool = False
    """Improved DDPG change 1: two critics, the target uses the smaller target value (Eq. 18). TD3 and SAC: on."""


@dataclass(frozen=True)
class DeterministicConfig(CriticsConfig):
    """The hyperparameters of a deterministic actor's agent (DDPG, improved DDPG, TD3) beside the shared ones
    (:class:`~invpend.agents.config.AgentConfig`): its critics (twin or one), its exploration noise and the smoothing
    of its target action."""

    target_smoothing: bool = False
    """Improved DDPG change 2: clipped Gaussian noise on the target action (Eq. 19). TD3: on."""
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

    def __post_init__(self):
        check_fields(self, {name: (non_negative, ">= 0") for name in (
            "ou_sigma", "ou_theta", "sigma_decay", "gaussian_sigma", "smoothing_sigma", "smoothing_clip")},
            {"noise": ("ou", "gaussian")})


@dataclass(frozen=True)
class DDPGConfig(DeterministicConfig):
    """DDPG's and the improved DDPG's own hyperparameters (Lillicrap et al. 2016; Hu et al. 2023, section 3)."""

    target_update_every: int = 1
    """Soft target update every this many gradient updates (*ours*: 1; Table 2's undefined
    "target update frequency 10" can be set here)."""

    def __post_init__(self):
        super().__post_init__()
        check_fields(self, {"target_update_every": (positive, "positive")})


@dataclass(frozen=True)
class TD3Config(DeterministicConfig):
    """TD3's own hyperparameters: a deterministic actor's (its exploration, its target smoothing) and the delay."""

    policy_delay: int = 2
    """The actor and the target networks are updated every this many critic updates."""

    def __post_init__(self):
        super().__post_init__()
        check_fields(self, {"policy_delay": (whole_at_least(1), "a whole number >= 1")})


@dataclass(frozen=True)
class SACConfig(CriticsConfig):
    """SAC's own hyperparameters (Haarnoja et al. 2018): its critics (twin by default), the entropy's tuning and the
    targets' period."""

    entropy_coefficient: float = 1.0
    """The entropy coefficient alpha at the start; it is then tuned automatically (Adam at ``actor_lr``) so that the
    policy's entropy approaches ``target_entropy`` (Stable-Baselines3's ``ent_coef="auto"``)."""
    target_entropy: float = -1.0
    """The entropy the tuning of alpha aims at (minus the action's dimension, SAC's default)."""
    target_update_every: int = 1
    """Soft target update every this many gradient updates."""

    def __post_init__(self):
        check_fields(self, {"entropy_coefficient": (positive, "positive"),
                            "target_update_every": (positive, "positive"), "target_entropy": (math.isfinite, "finite")})

