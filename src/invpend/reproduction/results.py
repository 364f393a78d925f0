"""What the paper's experiments produce and the report reads: the plan of a reproduction, one
controller's runs over seeds, and summaries over seeds. It imports no other module of the reproduction, so that
:mod:`invpend.reproduction.experiments` and :mod:`invpend.reproduction.report` both use it without importing each
other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from invpend.evaluation.simulate import EXPERIMENT_DURATION, EXPERIMENTS

__all__ = ["EXPERIMENTS", "EXPERIMENT_DURATION", "ControllerRuns", "Plan", "Summary", "summary"]



@dataclass
class Plan:
    """What ``invpend reproduce`` runs: every training group stops at its first behavioural success."""

    seeds: list[int]
    """Seeds of every fast-preset group (both agents and the ablation's variants)."""
    paper_seeds: list[int] = None  # type: ignore[assignment]  # None: the default, set in __post_init__
    """Seeds of the paper-preset groups (default: ``seeds``)."""
    paper_episodes: int = 1000
    """Episode budget of the paper's preset."""
    fast_episodes: int = 150
    """Episode budget of the fast preset."""
    patience: int = 4
    """The fast-preset agents (nominal and randomised) stop this many validation-suite evaluations (every 5
    episodes and after every successful one) after their first success without a better rank, and keep the
    best-ranked policy."""
    hardware_patience: int | None = None
    """Evaluations (one per episode) the hardware agent trains on without a better score (default: the hardware
    preset's, :data:`~invpend.training.presets.HARDWARE_PATIENCE`)."""
    randomised_seeds: list[int] = None  # type: ignore[assignment]  # None: the default, set in __post_init__
    """Seeds of improved DDPG trained with domain randomisation (default: the first 5 of ``seeds``)."""
    randomised_episodes: int = None  # type: ignore[assignment]  # None: the default, set in __post_init__
    """Episode budget of the randomised training (default: ``fast_episodes``)."""
    quick: bool = False
    """A quick run (fewer seeds and episodes): the report says so in its title."""

    def __post_init__(self):
        if self.paper_seeds is None:
            self.paper_seeds = list(self.seeds)
        if self.randomised_seeds is None:
            self.randomised_seeds = list(self.seeds[:5])
        if self.randomised_episodes is None:
            self.randomised_episodes = self.fast_episodes

    @classmethod
    def full(cls, n_seeds: int | None = None) -> Plan:
        """20 seeds per fast-preset group and 10 per paper-preset agent (``n_seeds`` for both if given)."""
        if n_seeds is not None:
            return cls(seeds=list(range(n_seeds)))
        return cls(seeds=list(range(20)), paper_seeds=list(range(10)))

    @classmethod
    def quick_plan(cls, n_seeds: int = 3) -> Plan:
        return cls(seeds=list(range(n_seeds)), paper_episodes=40, fast_episodes=60, patience=1, hardware_patience=10,
                   randomised_seeds=[0], randomised_episodes=100, quick=True)


@dataclass
class ControllerRuns:
    """One controller in both experiments, over seeds (one entry for a classical controller)."""

    label: str
    """The controller's name in tables and file names."""
    initial: str
    """Where its experiments start: 'hanging' or 'upright'."""
    metrics: dict = field(default_factory=dict)
    """experiment -> list of metric dicts (:func:`invpend.evaluation.metrics`), one per seed."""
    shown: dict = field(default_factory=dict)
    """experiment -> the Trajectory drawn and saved (the first seed's)."""
    seeds: list = field(default_factory=list)
    """The seeds in the order of ``metrics``."""


class Summary(NamedTuple):
    """Median, smallest and largest of the finite values among ``total``; NaN where there are none."""

    median: float
    low: float
    high: float
    count: int  # type: ignore[assignment]  # the finite values' count, beside tuple's count()
    total: int


def summary(values) -> Summary:
    """The :class:`Summary` of ``values``, which may hold None and NaN (left out of the statistics)."""
    values = list(values)
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return Summary(math.nan, math.nan, math.nan, 0, len(values))
    return Summary(float(np.median(v)), float(v.min()), float(v.max()), len(v), len(values))
