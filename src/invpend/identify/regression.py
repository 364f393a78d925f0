"""The equation-error estimate of a rig: its equations of motion regressed on smoothed derivatives of its log, as a
control engineer does by hand before any simulation (Ljung, *System Identification*, 2nd ed., 1999, sec. 7.3).

The pole's equation, divided by ``m l`` (:mod:`invpend.rig.plant`), is linear in its unknowns::

    theta'' = a g sin(theta) - b cos(theta) x'' - c theta'     a = b = 1/L, L = (J_c + m l^2) / (m l)

and the cart's, with the pole's substituted for ``cos(theta) theta''``, is linear in the masses over the command's
gain G (newtons per unit)::

    u = [(M + m) x'' + m l ((g sin cos - cos^2 x'') / L - sin theta'^2) + b_c x' + F_c tanh(x'/v_c) - F_0] / G

Nothing is simulated, so nothing diverges: the estimate holds where a simulation of the pole held upright by
feedback falls within a few of its time constants. It is biased (the second derivatives carry the encoders' noise,
and in closed loop the command is correlated with it), so it is the shooting fit's first guess, not its answer.

The same regression reads a log's conventions: a pole counted 0 hanging gives ``a, b < 0``; a pole or a cart counted
against the command's sense gives ``b < 0`` (the cart's own regression then tells which: its mass comes out negative
when x is counted against the command).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from invpend.identify.log import RigLog
from invpend.rig.params import PlantParams

__all__ = ["WINDOW", "Regression", "regress", "smoothed"]

WINDOW = 0.1
"""The smoothing window in s: a cubic Savitzky-Golay filter over it gives the derivatives. A tenth of a second is a
few encoder counts of motion at the swinging pole's speeds and well inside its period (about 1 to 1.5 s)."""
DRY_SPEED = 0.005
"""m/s: the dry friction's smoothing speed the regression assumes (the fit's own is fitted)."""
SIGNIFICANT = 4.0
"""How many standard errors a coefficient must be from zero for its sign to count (the errors widened by the
smoothing's window, over which the residuals are correlated)."""


def smoothed(y: np.ndarray, period: float, window: float = WINDOW) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, y', y'') of a column sampled every ``period`` s, by a cubic Savitzky-Golay filter over ``window`` s
    (Savitzky and Golay, "Smoothing and differentiation of data by simplified least squares procedures", 1964): a
    cubic fitted by least squares to each window of rows, its value and derivatives taken at the window's centre,
    and at the log's ends the first and last windows' cubics at their rows (``scipy.signal.savgol_filter``'s
    ``mode="interp"``, to which it is equal to rounding; scipy.signal is not imported for it, for it imports
    scipy.stats: 0.6 s of a first ``identify``)."""
    n = max(5, int(round(window / period)) | 1)
    n = min(n, len(y) - 1 if len(y) % 2 == 0 else len(y))
    half = n // 2
    rows = np.arange(n) - half
    fit = np.linalg.pinv(np.vander(rows, 4, increasing=True))  # a window's values -> its cubic's coefficients
    y = np.asarray(y, float)
    out = []
    for d in (0, 1, 2):
        # the d-th derivative of each power s^k at each row of a window: k! / (k - d)! s^(k - d)
        powers = np.array([math.perm(k, d) * rows.astype(float) ** max(k - d, 0) for k in range(4)]).T
        weights = powers @ fit / period**d  # (row where it is taken, the window's values)
        inner = np.correlate(y, weights[half], mode="valid")
        out.append(np.concatenate([weights[:half] @ y[:n], inner, weights[half + 1:] @ y[len(y) - n:]]))
    return out[0], out[1], out[2]


@dataclass(frozen=True)
class Regression:
    """What :func:`regress` found."""

    length: float
    """L = (J_c + m l^2) / (m l) in m, the pole's equivalent pendulum (NaN where the pole does not move)."""
    gravity_term: tuple[float, float]
    """(a, its t statistic): the coefficient on g sin(theta) in the pole's equation, 1/L if the angle is invpend's."""
    cart_term: tuple[float, float]
    """(b, its t statistic): the coefficient on -cos(theta) x'', 1/L if x and theta count in the command's sense."""
    cart_mass_term: tuple[float, float]
    """((M + m) / G, its t statistic): negative where x counts against the command."""
    values: dict[str, float]
    """The plant's parameters the regression gives (those it can: a mass needs the gain or the other mass)."""
    command_gain: float
    """Newtons per unit of the command: given, or from a weighed mass (NaN where neither)."""
    pole_fit: float
    """R^2 of the pole's equation with free coefficients: how much of the pole's angular acceleration the physics
    explains (0 where the pole does not move)."""
    feedback: float
    """R^2 of the command regressed on the state (x, x', sin theta, theta'): near 1 when the command is the state's
    feedback (a controller's log), near 0 when it is played open loop."""

    def sign_of(self, term: tuple[float, float]) -> int:
        """+1 or -1 where ``term`` is significant (:data:`SIGNIFICANT`), else 0."""
        value, t = term
        return int(np.sign(value)) if abs(t) >= SIGNIFICANT else 0


def _lag(u: np.ndarray, lag: float, period: float) -> np.ndarray:
    """``u`` through a first-order lag of ``lag`` s (the actuator's), sampled every ``period``."""
    if lag <= 0:
        return u
    from scipy.signal import lfilter

    a = period / (lag + period)
    return lfilter([a], [1.0, a - 1.0], u)


def _least_squares(a: np.ndarray, y: np.ndarray, correlated: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(coefficients, their t statistics, R^2) of y ~ a, the errors widened by ``correlated`` rows."""
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ coef
    dof = max(len(y) - a.shape[1], 1)
    s2 = float(r @ r) / dof * correlated
    cov = np.linalg.pinv(a.T @ a) * s2
    t = coef / np.sqrt(np.maximum(np.diag(cov), 1e-300))
    total = float(np.sum((y - y.mean()) ** 2))
    return coef, t, 1.0 - float(r @ r) / total if total > 0 else 0.0


def regress(log: RigLog, facts: PlantParams, command_gain: float | None = 1.0, known: tuple[str, ...] = (),
            usable: np.ndarray | None = None) -> Regression:
    """The equation-error estimate of the rig behind ``log`` (its angle zeroed: :func:`~invpend.identify.log.zeroed`)
    on the rows ``usable`` (default all; the end stops' contacts and lost readings are best left out), the actuator's
    lag taken from ``facts``. ``command_gain`` None: the gain from a weighed mass in ``known`` where there is one."""
    p = log.period
    x, xd, xdd = smoothed(log.x, p)
    th, thd, thdd = smoothed(log.theta, p)
    u = smoothed(_lag(log.command, facts.actuator_lag, p), p)[0]
    edge = max(2, int(round(WINDOW / p)))
    keep = np.zeros(len(x), bool)
    keep[edge:-edge] = True
    if usable is not None:
        keep &= usable
    g, window = facts.gravity, max(1, int(round(WINDOW / p)))
    sin, cos = np.sin(th), np.cos(th)
    pole = np.stack([g * sin, -cos * xdd, -thd], axis=1)[keep]
    nan = (math.nan, 0.0)
    moving = np.ptp(log.theta[keep]) > 4 * 2 * math.pi / facts.theta_counts if keep.any() else False
    if not moving or keep.sum() < 10 * window:
        return Regression(math.nan, nan, nan, nan, {}, math.nan, 0.0, _feedback(u, x, xd, sin, thd, keep))
    a, ta, pole_fit = _least_squares(pole, thdd[keep], window)
    # the length from both terms together, as the physics ties them (a = b = 1/L)
    tied, _, _ = _least_squares(np.stack([g * sin - cos * xdd, -thd], axis=1)[keep], thdd[keep], window)
    length = 1.0 / tied[0] if tied[0] > 0 else math.nan
    r = (g * sin * cos - cos**2 * xdd) / length - sin * thd**2 if math.isfinite(length) else np.zeros_like(x)
    cart = np.stack([xdd, r, xd, np.tanh(xd / DRY_SPEED), -np.ones_like(x)], axis=1)[keep]
    k, tk, _ = _least_squares(cart, u[keep], window)
    values: dict[str, float] = {}
    rod = facts.pole_inertia != "point"
    half = 0.75 * length if rod else length
    gain = command_gain if command_gain is not None else math.nan
    if command_gain is None and "pole_mass" in known and k[1] > 0 and math.isfinite(half):
        gain = facts.pole_mass * half / k[1]
    elif command_gain is None and "cart_mass" in known and k[0] - k[1] / half > 0:
        gain = facts.cart_mass / (k[0] - k[1] / half)
    if math.isfinite(half) and 0.01 < half < 5.0:
        values["pole_half_length"] = half
    if math.isfinite(gain) and math.isfinite(half):
        pole_mass = gain * k[1] / half
        cart_mass = gain * k[0] - pole_mass
        if pole_mass > 0 and cart_mass > 0:
            values.update(pole_mass=pole_mass, cart_mass=cart_mass)
        if k[2] > 0:
            values["cart_friction"] = gain * k[2]
        if k[3] > 0:
            values["coulomb_friction"] = gain * k[3]
    return Regression(length, (float(a[0]), float(ta[0])), (float(a[1]), float(ta[1])), (float(k[0]), float(tk[0])),
                      values, float(gain), pole_fit, _feedback(u, x, xd, sin, thd, keep))


def _feedback(u, x, xd, sin, thd, keep) -> float:
    """R^2 of the command on the state (:attr:`Regression.feedback`)."""
    if keep.sum() < 10:
        return 0.0
    state = np.stack([x, xd, sin, thd, np.ones_like(x)], axis=1)[keep]
    return max(0.0, _least_squares(state, u[keep], 1)[2])
