"""The equation-error regression's smoothing: the Savitzky-Golay filter it computes itself."""

import numpy as np
import pytest
from scipy.signal import savgol_filter

from invpend.identify.regression import WINDOW, smoothed


@pytest.mark.parametrize("rows, period", [(25000, 0.001), (1000, 0.02), (12, 0.02), (7, 0.02)])
def test_smoothing_is_scipys_savitzky_golay_filter(rows, period):
    """Value and two derivatives as ``scipy.signal.savgol_filter(mode="interp")`` gives them, ends included, on a
    noisy signal, for a 1 kHz log, a 20 ms one and logs shorter than the window."""
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(size=rows)) * 0.01 + np.sin(np.arange(rows) * period * 5)
    window = max(5, int(round(WINDOW / period)) | 1)
    window = min(window, rows - 1 if rows % 2 == 0 else rows)
    for deriv, ours in enumerate(smoothed(y, period)):
        theirs = savgol_filter(y, window, 3, deriv=deriv, delta=period)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-11 * np.max(np.abs(theirs)))


def test_a_cubic_is_differentiated_exactly():
    """A cubic is its own fit in every window: its derivatives come out exact at every row, the ends too."""
    t = np.arange(300) * 0.01
    y = 0.3 - 2.0 * t + 0.7 * t**2 - 0.25 * t**3
    value, slope, curvature = smoothed(y, 0.01)
    np.testing.assert_allclose(value, y, atol=1e-9)
    np.testing.assert_allclose(slope, -2.0 + 1.4 * t - 0.75 * t**2, atol=1e-8)
    np.testing.assert_allclose(curvature, 1.4 - 1.5 * t, atol=1e-6)
