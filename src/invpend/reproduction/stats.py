"""Statistics over seeds, as Agarwal et al. recommend ("Deep reinforcement learning at the edge of the
statistical precipice", NeurIPS 2021): the median and the interquartile mean with bootstrap confidence
intervals, the probability of improvement, and "solved by episode k" curves with binomial intervals.

The resampling is scipy's (``scipy.stats.bootstrap``, percentile intervals); with one task per
comparison, rliable's stratified bootstrap is the same as resampling each agent's seeds on its own,
which is what scipy does with several independent samples. Every interval is seeded, so a report
gives the same numbers each time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 2000
SEED = 0


class Estimate(NamedTuple):
    """A point estimate with its confidence interval over ``n`` seeds (NaN where undefined)."""

    value: float
    low: float
    high: float
    n: int

    def excludes(self, x: float) -> bool:
        """Whether the interval lies wholly on one side of ``x``."""
        return self.low > x or self.high < x


NAN = Estimate(math.nan, math.nan, math.nan, 0)


def iqm(x, axis=-1):
    """The interquartile mean: the mean of the middle 50 % of the values (``scipy.stats.trim_mean``)."""
    return stats.trim_mean(x, 0.25, axis=axis)


def _median(x, axis=-1):
    return np.median(x, axis=axis)


AGGREGATES: dict[str, Callable[[np.ndarray], Any]] = {"median": _median, "iqm": iqm, "mean": np.mean}


def interval(values, aggregate: str = "iqm") -> Estimate:
    """``aggregate`` ('median', 'iqm' or 'mean') of the finite ``values`` with its bootstrap interval."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if len(x) == 0:
        return NAN
    func = AGGREGATES[aggregate]
    point = float(func(x))
    if len(x) < 2 or np.all(x == x[0]):
        return Estimate(point, point, point, len(x))
    res = stats.bootstrap((x,), func, n_resamples=RESAMPLES, confidence_level=CONFIDENCE, method="percentile",
                          vectorized=True, rng=np.random.default_rng(SEED))
    return Estimate(point, float(res.confidence_interval.low), float(res.confidence_interval.high), len(x))


def probability_of_improvement(better, worse, lower_is_better: bool = True) -> Estimate:
    """P(a run of ``better`` beats a run of ``worse``), ties counted half, with its bootstrap interval.

    With ``lower_is_better`` (episodes to success), "beats" means a smaller value. 0.5: no difference.
    """
    x = np.asarray([v for v in better if v is not None and np.isfinite(v)], dtype=float)
    y = np.asarray([v for v in worse if v is not None and np.isfinite(v)], dtype=float)
    if len(x) == 0 or len(y) == 0:
        return NAN
    sign = -1.0 if lower_is_better else 1.0

    def prob(a, b, axis=-1):
        diff = sign * (a[..., :, None] - b[..., None, :])
        return np.mean((diff > 0) + 0.5 * (diff == 0), axis=(-2, -1))

    point = float(prob(x, y))
    if len(x) < 2 or len(y) < 2:
        return Estimate(point, math.nan, math.nan, min(len(x), len(y)))
    res = stats.bootstrap((x, y), prob, n_resamples=RESAMPLES, confidence_level=CONFIDENCE, method="percentile",
                          vectorized=True, rng=np.random.default_rng(SEED))
    low, high = res.confidence_interval
    return Estimate(point, float(low), float(high), min(len(x), len(y)))


def censored(episodes, budget: int) -> list[float]:
    """Episodes to success with the runs that never solved counted at ``budget`` (their true value is
    larger: a conservative stand-in that keeps them in the statistics)."""
    return [float(budget if e is None else e) for e in episodes]


def share(count: int, n: int) -> Estimate:
    """The share ``count / n`` of seeds with its exact (Clopper-Pearson) 95 % interval (``scipy.stats.binomtest``)."""
    ci = stats.binomtest(int(count), int(n)).proportion_ci(CONFIDENCE, method="exact")
    return Estimate(count / n, float(ci.low), float(ci.high), int(n))


def solved_by_episode(episodes, budget: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fraction of seeds solved by each episode 1..budget, with exact (Clopper-Pearson) 95 % bands.

    :return: (episode numbers, fraction, lower band, upper band)
    """
    n = len(episodes)
    k = np.arange(1, budget + 1)
    first = np.asarray([np.inf if e is None else e for e in episodes], dtype=float)
    solved = (first[None, :] <= k[:, None]).sum(axis=1)
    bands = {s: share(s, n) for s in set(solved.tolist())}
    low = np.array([bands[s].low for s in solved])
    high = np.array([bands[s].high for s in solved])
    return k, solved / n, low, high
