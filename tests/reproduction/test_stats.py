"""Intervals over seeds: known values, and intervals that behave as intervals should."""

import numpy as np
import pytest

from invpend.reproduction.stats import censored, interval, iqm, probability_of_improvement, solved_by_episode


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm(np.arange(1.0, 9.0)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm(np.array([1.0, 2.0, 3.0, 1000.0])) == pytest.approx(2.5)  # the outlier does not count


def test_interval_contains_the_point_and_narrows_with_more_seeds():
    rng = np.random.default_rng(0)
    few, many = interval(rng.normal(10, 2, 10)), interval(rng.normal(10, 2, 200))
    for e in (few, many):
        assert e.low <= e.value <= e.high
    assert (many.high - many.low) < (few.high - few.low)
    assert many.low < 10 < many.high
    assert interval([3.0, None, float("nan")]).n == 1  # missing values are left out


def test_interval_is_reproducible():
    x = np.random.default_rng(1).normal(size=15)
    assert interval(x, "median") == interval(x, "median")


def test_probability_of_improvement():
    sure = probability_of_improvement([1, 2, 3, 4, 5], [10, 11, 12, 13, 14])
    assert sure.value == 1.0 and sure.excludes(0.5)
    same = np.random.default_rng(2).normal(size=(2, 20))
    tie = probability_of_improvement(same[0], same[1])
    assert not tie.excludes(0.5) and 0.2 < tie.value < 0.8
    assert probability_of_improvement([1, 1], [1, 1]).value == 0.5  # ties count half
    assert probability_of_improvement([5, 6], [1, 2], lower_is_better=False).value == 1.0


def test_unsolved_runs_count_at_the_budget_and_in_the_curve():
    assert censored([3, None, 7], 100) == [3.0, 100.0, 7.0]
    k, frac, low, high = solved_by_episode([3, None, 7, 7], 10)
    assert k[0] == 1 and len(k) == 10
    np.testing.assert_allclose(frac[[0, 2, 6, 9]], [0, 0.25, 0.75, 0.75])
    assert np.all(low <= frac) and np.all(frac <= high) and high[0] > 0


def test_a_share_of_seeds_has_its_exact_clopper_pearson_interval():
    """All of n seeds: the lower end is (alpha / 2) ** (1 / n), the upper 1; none: the mirror image."""
    from invpend.reproduction.stats import share

    every, none = share(12, 12), share(0, 12)
    assert every.value == 1.0 and every.high == 1.0 and every.low == pytest.approx(0.025 ** (1 / 12))
    assert none.value == 0.0 and none.low == 0.0 and none.high == pytest.approx(1 - 0.025 ** (1 / 12))
    some = share(11, 12)
    assert some.low < 11 / 12 < some.high and some.n == 12
