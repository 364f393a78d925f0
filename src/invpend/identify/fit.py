"""Grey-box identification of a rig from its log: the rig's own step (:mod:`invpend.rig.step`), differentiated in
JAX, fitted to the logged encoder readings by multiple shooting.

The log is simulated at its own period (the rig's controller may run at another), the command held between rows;
a log faster than :data:`FINEST` at a multiple of its period, the mean of its rows' commands held over each step.
It is cut into segments of :data:`SEGMENT` seconds. Each segment starts from a state of its own (the cart's
and pole's positions and velocities and the actuator's force), fitted beside the rig's parameters, and is
simulated through the logged commands; the residuals are the simulated positions minus the logged ones, each
channel scaled by its noise. Short segments keep the problem close to linear, so that a poor first guess (the
paper's plant) still converges, and the chaos of a pole swinging over the top cannot build up (Bock and Plitt
1984; Ribeiro et al., "Multiple shooting for system identification", 2020). scipy's ``least_squares`` (trust
region reflective, within bounds) solves it with the Jacobian from ``jax.jacfwd``, segment by segment.

Uncertainty comes from the curvature: the covariance ``s^2 (J^T J)^-1`` of the rig's parameters with every
segment's state profiled out, widened by the residuals' correlation in time (an effective sample size from their
lag-1 autocorrelation, as for an AR(1) error). A parameter whose 95 % interval is wide against what matters for
control (the table of :mod:`invpend.identify.parameters`) is reported as not identified.

The last :data:`HELD_OUT` of the log is held out of the fit: on it each second is predicted from a state fitted
to its first 0.2 s only, and the error of that prediction is the fit's report.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares

from invpend._jax import QUICK_TO_COMPILE, float64, jax, jit, jnp
from invpend.errors import InvalidValue, is_real, shown
from invpend.identify.log import RigLog
from invpend.identify.parameters import (
    DELAY,
    FITTED,
    FORCE,
    OF_THE_LOG,
    PARAMETERS,
    ROWS,
    check_gain_or_mass,
    with_command_limit,
)
from invpend.rig import step as rig
from invpend.rig.params import CONTROL_PERIOD, PlantParams
from invpend.rig.variation import fixed

__all__ = ["FITTED", "Identification", "identify"]

HISTORY = 3
"""The periods of command before each segment that a reading delay may reach back to."""
SCALE = np.array([ROWS[name].scale for name in PARAMETERS])
"""Each parameter's typical size (:data:`~invpend.identify.parameters.TABLE`)."""
SEGMENT = 0.5
"""Seconds per shooting segment (25 periods at 20 ms), where the pole hangs."""
UPRIGHT = 0.25
"""The share of a log's rows with the pole above the horizontal from which it is a log of the pole held up (a
balancing controller's, a swing-up's): its segments and its held-out horizon are then bounded by the upright
pole's unstable mode (:func:`unstable_rate`)."""
SEGMENT_SPAN = 1.25
"""A held-up pole's segments last at most this many of the unstable mode's time constants 1/lambda (0.25 s for a
pole of 0.33 m to its centre): a simulation from a slightly wrong state grows as exp(lambda t), and over longer
segments a shooting fit prefers slow, wrong models (a 1 kHz LQR log of a MuJoCo rig: the pole's length 43 % off
in 0.5 s segments, 1 % in 0.25 s)."""
HORIZON_SPAN = 2.0
"""A held-up pole's held-out predictions reach this many time constants 1/lambda past their head, not the
second of a hanging pole's: beyond it the predicted pole falls whatever the model."""
FINEST = 0.005
"""The shortest step the fit simulates at, in s: a faster log at the multiple of its period no longer than this,
each step holding the mean of its rows' commands (the same impulse; why it costs the fit nothing: the own-rig guide,
"Logs of a real rig"). What the model cannot show is found at the log's own rate (:func:`blocked_periods`)."""
READINGS = 25
"""The most readings a segment compares, evenly spaced (every reading at 20 ms, every 20th at 1 kHz): readings
closer than the pole's and cart's motion changes add cost and correlated noise, not information. No command is
skipped: each acts over its own period (or its share of a step, :data:`FINEST`)."""
MAX_SEGMENTS = 64
"""The most segments fitted (32 s of log), spread evenly over a longer log's moving parts: a long log then costs
what 32 s do, and its parts all count."""
HELD_OUT = 0.25
"""The share of the log, at its end, held out of the fit."""
PREDICT = (0.2, 1.0)
"""On the held-out part: fit the state on the first 0.2 s of each second, predict the other 0.8 s."""
RK4_REACH = 2.5
"""The fit's sharpest dry friction: ``F_c / (M v_c)`` times the substep at most this (RK4's region of stability ends at
2.785 on the negative axis; past it the cart's speed chatters about zero where it should stand still)."""
LOCAL_SCALE = np.array([1e-3, 0.05, 1e-3, 0.05, 0.5])
"""The segment states' typical offsets from their first guess: x (m), x_dot, theta (rad), theta_dot, force (N)."""


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` found."""

    plant: PlantParams
    """The facts with the fitted values."""
    values: dict[str, float]
    intervals: dict[str, tuple[float, float]]
    """95 % intervals."""
    identified: dict[str, bool]
    fit_seconds: float
    held_out_seconds: float
    held_out_rms: dict[str, float]
    """The held-out prediction's root-mean-square error: 'x' in m and 'theta' in rad, beside 'x_prior' and
    'theta_prior', the same for the first guess."""
    held_out: dict[str, np.ndarray]
    """For the figure: 't', the logged 'x' and 'theta', and the predicted 'x_fit', 'theta_fit' (NaN where the
    state was fitted)."""
    log_period: float = 0.02
    """The logs' period in s (the median gap between their time stamps)."""
    step: float = 0.02
    """The fit's step in s: the log's period, or a multiple of a log faster than :data:`FINEST` (:func:`simulated`)."""
    jitter: float = 0.0
    """The largest gap's distance from that period, as a share of it."""
    used_seconds: float = 0.0
    """The seconds of log the fit's segments span (the cart moving; at most :data:`MAX_SEGMENTS` segments)."""
    segments: int = 0
    """How many segments of :data:`SEGMENT` s the fit used."""
    command_gain: float = 1.0
    """Newtons per unit of the log's command: the fact given, or fitted (then in :attr:`intervals`)."""
    force_offset: float = 0.0
    """The constant force on the cart the fit found, in N (in :attr:`intervals`)."""
    reading_delay: float = 0.0
    """The delay the fit found between a command's row and its effect in the readings, in s (in :attr:`intervals`)."""
    segments_at: tuple = ()
    """Where each segment fitted starts, in s of its log's time stamps: (log's index, t) pairs. Between them the cart
    stood still, hit an end stop or the pole's sensor jumped (:func:`blocked_periods`)."""
    segment_seconds: float = SEGMENT
    """Each segment's length in s (:func:`segment_seconds`)."""
    held_out_horizon: float = PREDICT[1] - PREDICT[0]
    """How far past its head, in s, each held-out prediction reaches (:data:`HORIZON_SPAN`)."""
    upright: float = 0.0
    """The share of the fitted rows with the pole above the horizontal (:func:`upright_share`)."""
    feedback: float = 0.0
    """R^2 of the command on the state (:attr:`~invpend.identify.regression.Regression.feedback`)."""
    first_guess: dict = dataclasses.field(default_factory=dict)
    """The values the equation-error estimate gave the first guess (:mod:`invpend.identify.regression`)."""
    notes: tuple[str, ...] = ()
    """What the fit chose and why, and what its intervals assume, one sentence each."""


def _noise_floor(plant: PlantParams) -> np.ndarray:
    """Each channel's measurement noise (x in m, theta in rad): the encoders' quantisation, or a floor."""
    x = plant.x_resolution / math.sqrt(12) if plant.x_resolution > 0 else 0.0
    theta = 2 * math.pi / plant.theta_counts / math.sqrt(12) if math.isfinite(plant.theta_counts) else 0.0
    return np.array([max(x, 1e-5), max(theta, 1e-4)])


SUBSTEP = CONTROL_PERIOD / PlantParams().substeps
"""The longest RK4 substep the fit takes, in s: the default rig's (2 ms); a rig whose own is longer is simulated at
its own, one whose own is shorter at this (the fit's error is the log's noise and the model's, not the
integrator's)."""


def log_wiring(facts: PlantParams, period: float) -> rig.Wiring:
    """The rig's loop at the fit's step ``period``: RK4 substeps of at most the longer of :data:`SUBSTEP` and the
    facts' own."""
    longest = max(SUBSTEP, facts.control_period / facts.substeps)
    return rig.Wiring(substeps=max(1, math.ceil(period / longest - 1e-9)), dt=period)


def _sharpest(values: dict, wiring: rig.Wiring):
    """``values`` with the dry friction's speed v_c no smaller than RK4 at the loop's substeps resolves
    (:data:`RK4_REACH`): a rail that sticks pulls the fit towards a true sign, and past the integrator's stability
    the simulated cart chatters instead of sticking."""
    values = dict(values)
    rate = RK4_REACH * wiring.substeps / wiring.dt
    floor = values["coulomb_friction"] / (values["cart_mass"] * rate) * (1 + 1e-6)
    values["coulomb_speed"] = jnp.maximum(values["coulomb_speed"], floor) if isinstance(floor, jax.Array) \
        else max(values["coulomb_speed"], floor)
    return values


def _plant_values(z) -> dict:
    """The plant's fitted parameters (:data:`FITTED`) of the scaled parameters ``z``, by name."""
    n = len(FITTED)
    return dict(zip(FITTED, z[:n] * SCALE[:n], strict=True))


def _rig(z, facts: PlantParams, wiring: rig.Wiring):
    return fixed(_sharpest(_plant_values(z), wiring), facts)


def _of_the_log(z) -> tuple:
    """(the command's gain in N per unit, the constant force in N, the reading delay in s) of the scaled
    parameters ``z``."""
    n = len(FITTED)
    return tuple(z[n + i] * SCALE[n + i] for i in range(len(OF_THE_LOG)))


def with_history(command: np.ndarray, start: int | np.integer, periods: int) -> np.ndarray:
    """``command[start:start + periods]`` after the :data:`HISTORY` commands before it (the first command repeated
    before the log's start)."""
    return command[np.clip(np.arange(start - HISTORY, start + periods), 0, len(command) - 1)]


def _delayed(commands, delay, dt: float, xp=jnp):
    """The commands that act over each period of a segment whose readings lag by ``delay`` s: ``commands``' last
    axis holds :data:`HISTORY` earlier ones first (:func:`with_history`), which the delay reaches. Delayed by a
    fraction of a period, a held command acts partly over the next: the period's mean of the two."""
    count = commands.shape[-1]
    at = xp.arange(count - HISTORY) + HISTORY - delay / dt
    if xp is jnp:
        return jnp.interp(at, jnp.arange(count, dtype=at.dtype), commands)
    return np.apply_along_axis(lambda row: np.interp(at, np.arange(count), row), -1, commands)


def _simulate(z, local, commands, facts: PlantParams, wiring: rig.Wiring):
    """Positions (x, theta) at the segment's start and after each of its commands, (len(commands) - HISTORY + 1, 2):
    ``commands`` holds :data:`HISTORY` earlier ones first (:func:`with_history`), which a reading delay reaches."""
    p = _rig(z, facts, wiring)
    gain, offset, delay = _of_the_log(z)
    start = local[:4]
    state = rig.RigState(start, local[4], jnp.zeros(rig.MAX_DELAY + 1, float), jnp.zeros(2, float),
                         jnp.zeros((), float))

    def period(state, u):
        state = rig.drive(state, gain * u, p, wiring, offset)
        return state, state.plant[jnp.array([0, 2])]

    _, positions = jax.lax.scan(period, state, _delayed(commands, delay, wiring.dt))
    return jnp.concatenate([start[jnp.array([0, 2])][None], positions])


def _simulated_in_numpy(z: np.ndarray, local: np.ndarray, commands: np.ndarray, facts: PlantParams,
                        wiring: rig.Wiring) -> np.ndarray:
    """:func:`_simulate` of a few segments at once, (segments, periods + 1, 2), stepped in numpy
    (:data:`invpend.rig.step.NUMPY`): the held-out predictions, a few windows of a second or two, cost less
    so than compiling a program for them."""
    p = _rig(np.asarray(z, float), facts, wiring)
    gain, offset, delay = (float(v) for v in _of_the_log(np.asarray(z, float)))
    local = np.asarray(local, float)
    state = rig.RigState(local[:, :4].T, local[:, 4], np.zeros(rig.MAX_DELAY + 1), np.zeros(2), np.zeros(()))
    positions = [state.plant[[0, 2]]]
    for u in _delayed(np.asarray(commands, float), delay, wiring.dt, np).T:
        state = rig.drive(state, gain * u, p, wiring, offset, rig.NUMPY)
        positions.append(state.plant[[0, 2]])
    return np.stack(positions).transpose(2, 0, 1)


STILL = 0.02
"""The window in s over which a cart that moves at most two encoder counts stands still (one period at 20 ms)."""


def stuck_periods(log: RigLog, resolution: float) -> np.ndarray:
    """The log's periods in which the cart stood still (moved at most two counts over :data:`STILL` seconds up to
    this period's end, and over the window before): where a rig's static friction held it, which the smooth dry
    friction of invpend's model (a sign through zero, no stiction) cannot show."""
    k = max(1, int(round(STILL / log.period)))
    ahead = np.concatenate([log.x[k:], np.repeat(log.x[-1], k)])
    moved = np.abs(ahead - log.x)[:-1]  # over the k periods from each period's start
    small = moved <= 2 * max(resolution, 1e-5)
    return small & np.concatenate([np.ones(k, bool), small[:-k]])[:len(small)]


def segment_shape(period: float, seconds: float = SEGMENT) -> tuple[int, int]:
    """(periods, stride) of a segment of ``seconds`` at a log's ``period``, its readings compared every ``stride``
    periods (at most :data:`READINGS` of them)."""
    stride = max(1, math.ceil(seconds / period / READINGS - 1e-9))
    return stride * max(1, int(round(seconds / period / stride))), stride


def upright_share(logs: list[RigLog]) -> float:
    """The share of the rows of ``logs`` with the pole above the horizontal (theta zeroed: 0 upright)."""
    return float(np.mean(np.concatenate([np.cos(log.theta) > 0 for log in logs])))


def unstable_rate(plant: PlantParams) -> float:
    """lambda in 1/s: the growth rate of the upright pole's unstable mode, the largest real part of the eigenvalues
    of ``plant`` linearised upright at rest."""
    from invpend.rig.plant import linearise

    return float(np.max(np.linalg.eigvals(linearise(plant)[0]).real))


def segment_seconds(logs: list[RigLog], plant: PlantParams) -> float:
    """The shooting segments' length in s for ``logs`` on the first guess ``plant``: :data:`SEGMENT`, or for a
    held-up pole (:data:`UPRIGHT`) at most :data:`SEGMENT_SPAN` time constants of its unstable mode."""
    if upright_share(logs) < UPRIGHT:
        return SEGMENT
    return min(SEGMENT, SEGMENT_SPAN / unstable_rate(plant))


END_STOP = 0.005
"""How near the rail's end (m) a reading must be to count as at its end stop."""
IMPACT = 2.0
"""A reading at the end stop is a contact where the cart's acceleration there is beyond this many times the largest
the log shows away from the ends (its 99th percentile), and beyond :data:`MIN_IMPACT`: the stop's force, which the
model does not hold. A cart that friction or its command stops near the end is kept (the own-rig guide: "What the
model cannot show is cut", with the shared real log's figures)."""
MIN_IMPACT = 2.0
"""m/s^2: the least acceleration at the end stop that counts as a contact (:data:`IMPACT`), for a log with little
motion elsewhere."""


def end_stop_contacts(log: RigLog, track_limit: float) -> np.ndarray:
    """The log's periods in which the cart strikes an end stop (:data:`IMPACT`): the accelerations are second
    differences over :data:`STILL` (so that the encoders' counts do not swamp them at fast rates), and a contact
    marks the periods that difference spans."""
    n = len(log.t)
    contacts = np.zeros(max(n - 1, 0), bool)
    near = np.abs(log.x) >= track_limit - END_STOP
    k = max(1, int(round(STILL / log.period)))
    if not near.any():
        return contacts
    if n <= 2 * k:  # too short to tell a strike from an approach: near is cut
        return near[:-1] | near[1:]
    accel = np.zeros(n)
    accel[k:-k] = (log.x[2 * k:] - 2 * log.x[k:-k] + log.x[:-2 * k]) / (k * log.period) ** 2
    away = np.abs(accel[k:-k][~near[k:-k]])
    limit = max(IMPACT * float(np.percentile(away, 99)) if away.size else 0.0, MIN_IMPACT)
    for r in np.flatnonzero(near & (np.abs(accel) > limit)):
        contacts[max(0, r - k):r + k] = True
    return contacts


def blocked_periods(log: RigLog, resolution: float, track_limit: float) -> np.ndarray:
    """The log's periods the model cannot show: the cart standing still (:func:`stuck_periods`), striking an end
    stop (:func:`end_stop_contacts`), or the pole's sensor jumping (wrapping or saturating: more than a radian in a
    period)."""
    jumps = np.abs(np.diff(log.theta)) > 1.0
    lost = np.zeros(len(jumps), bool) if log.lost is None else log.lost[:-1] | log.lost[1:]  # the link lost a reading
    return stuck_periods(log, resolution) | end_stop_contacts(log, track_limit) | jumps | lost


def rows_per_step(period: float) -> int:
    """How many of a log's rows at ``period`` the fit simulates as one step (:data:`FINEST`)."""
    return max(1, int(FINEST / period + 1e-9))


def problem_period(period: float) -> float:
    """The fit's step for a log at ``period``, in s (:func:`rows_per_step`)."""
    return period * rows_per_step(period)


def simulated(log: RigLog, resolution: float = 0.0, track_limit: float = math.inf) -> tuple[RigLog, np.ndarray]:
    """(``log`` at the fit's step (:func:`rows_per_step`, :meth:`RigLog.averaged`), which of its steps the model cannot
    show: those with a row of :func:`blocked_periods` at the log's own rate)."""
    blocked = blocked_periods(log, resolution, track_limit)
    rows = rows_per_step(log.period)
    if rows == 1:
        return log, blocked
    coarse = log.averaged(rows)
    return coarse, np.asarray(blocked[:(len(coarse.t) - 1) * rows].reshape(-1, rows).any(axis=1))


def _segments(log: RigLog, length: int, stuck: np.ndarray, most: int = MAX_SEGMENTS):
    """(starts, commands (S, HISTORY + length), readings (S, length + 1, 3)) of ``log``'s segments: x, theta and the
    weight of each reading, 1 until the model first cannot show the segment (``stuck``, a period's entry:
    :func:`simulated`) and 0 from then on. Each segment starts at a period in which the cart moves; of more than
    ``most``, as many spread evenly."""
    found: list[int] = []
    may_start = ~stuck[:max(len(log.t) - length - 1, 0)]
    end = len(may_start)
    # the first period at or after each one where a segment may start (end where none), so that a long log's
    # segments are found in one pass
    following = np.minimum.accumulate(np.where(may_start, np.arange(end), end)[::-1])[::-1]
    s = 0
    while s < end and following[s] < end:
        start = int(following[s])
        found.append(start)
        s = start + length
    starts = np.asarray(found, int)
    if len(starts) > most:
        starts = starts[np.round(np.linspace(0, len(starts) - 1, most)).astype(int)]
    if not len(starts):
        return starts, np.zeros((0, HISTORY + length)), np.zeros((0, length + 1, 3))
    commands = np.stack([with_history(log.command, s, length) for s in starts])
    weights = [np.concatenate([[1.0], np.cumsum(stuck[s:s + length]) == 0]) for s in starts]
    readings = np.stack([np.stack([log.x[s:s + length + 1], log.theta[s:s + length + 1], w], axis=1)
                         for s, w in zip(starts, weights, strict=True)])
    return starts, commands, readings


def _first_states(log: RigLog, starts, z, facts: PlantParams) -> np.ndarray:
    """Each segment's first guess: its first reading, velocities by central differences, and the force the guessed
    actuator gives for the previous command."""
    x, th = log.x, log.theta
    prev, nxt = np.maximum(starts - 1, 0), np.minimum(starts + 1, len(x) - 1)
    span = (nxt - prev) * log.period
    deadband = float(z[FITTED.index("force_deadband")] * SCALE[FITTED.index("force_deadband")])
    u = float(_of_the_log(z)[0]) * log.command[prev] * (starts > 0)
    force = np.clip(u - np.clip(u, -deadband, deadband), -facts.force_limit, facts.force_limit)
    return np.stack([x[starts], (x[nxt] - x[prev]) / span, th[starts], (th[nxt] - th[prev]) / span, force], axis=1)


def _unfitted(facts: PlantParams) -> PlantParams:
    """``facts`` with its fitted parameters at the defaults: what a compiled residual takes as constant (the fitted
    ones come in as arguments)."""
    return facts.replace(**{name: getattr(PlantParams(), name) for name in FITTED})


def _residual(z, offset, guess, commands, readings, sigma, facts, wiring, stride):
    local = guess + offset * jnp.asarray(LOCAL_SCALE)
    error = (_simulate(z, local, commands, facts, wiring)[::stride] - readings[:, :2]) / sigma
    return (error * readings[:, 2:]).reshape(-1)


def _linearised_segment(z, offset, guess, commands, readings, sigma, facts, wiring, stride):
    """A segment's residuals and their Jacobian in the rig's parameters and its state, (R,), (R, n), (R, 5): forward
    mode over the parameters and the state together, the residuals its primal (as :func:`jax.jacfwd` computes it)."""
    n = z.shape[0]
    w = jnp.concatenate([z, offset])

    def residual(w):
        return _residual(w[:n], w[n:], guess, commands, readings, sigma, facts, wiring, stride)

    r, j = jax.vmap(lambda t: jax.jvp(residual, (w,), (t,)), out_axes=(None, -1))(jnp.eye(len(w), dtype=w.dtype))
    return r, j[:, :n], j[:, n:]


@partial(jit, static_argnames=("facts", "wiring", "stride"), compiler_options=QUICK_TO_COMPILE)
def _linearised(z, offsets, guess, commands, readings, sigma, *, facts, wiring, stride):
    """Every segment's :func:`_linearised_segment`: one program gives ``least_squares`` its residuals and its
    Jacobian, which it asks for at the point whose residuals it has just had (a program for the residuals alone
    would cost its compilation, and its evaluations besides)."""
    return jax.vmap(lambda o, g, c, r: _linearised_segment(z, o, g, c, r, sigma, facts, wiring, stride))(
        offsets, guess, commands, readings)


DENSE_UNKNOWNS = 200
"""The most unknowns (the rig's parameters and 5 per segment: 37 segments) solved with the Jacobian dense, each step
by its SVD (``tr_solver='exact'``); a larger problem's steps are solved iteratively on its block-sparse Jacobian
(``'lsmr'``), for the SVD's cost grows as the square of the unknowns (a 1 kHz log's 64 segments: 10 s on one core
where the SVD took 18)."""


EVALUATIONS = 200
"""The most residual evaluations of a solve (``least_squares``'s ``max_nfev``)."""
FIRST_TOLERANCE = 1e-6
"""The first solve (at the noise floor) stops where a step gains less than this share of its cost (``ftol``; the
refit, scipy's 1e-8): it gives the refit its start and the residuals' size per channel, which need no more. At
1e-8 the 1 kHz closed-loop log's first solve went on for 100 to 200 evaluations, by the rounding of the machine, for
the last 3 % of its cost; at 1e-6 it stops after 69 to 136 and the refit finds the same rig. Capped by evaluations
instead (at 100), it stopped where its chaotic path happened to be, and from one such point the refit traded the
actuator's lag for a reading delay (6 ms and 3.4 ms where the rig has 10 ms and none)."""


def _solver(unknowns: int, rig_varies: bool) -> tuple[dict, Callable]:
    """(scipy's ``least_squares`` options, the Jacobian in the form it takes) for a problem of ``unknowns``: the
    segments' states alone (``rig_varies`` false: the held-out heads) unbounded by MINPACK's Levenberg-Marquardt;
    else the bounded trust region, its steps solved exactly on the dense Jacobian up to :data:`DENSE_UNKNOWNS`,
    iteratively by LSMR on the block-sparse one beyond, without LSMR's regularisation (which the fit's weakly seen
    directions do not need: the 1 kHz closed-loop log's first solve converged in 124 evaluations instead of
    stopping at 200 unconverged, the rig found the same to 0.1 %); at most :data:`EVALUATIONS` of the residuals."""
    if not rig_varies:
        return {"method": "lm"}, lambda j: j.toarray()
    if unknowns <= DENSE_UNKNOWNS:
        return {"method": "trf", "tr_solver": "exact", "max_nfev": EVALUATIONS}, lambda j: j.toarray()
    return ({"method": "trf", "tr_solver": "lsmr", "tr_options": {"regularize": False}, "max_nfev": EVALUATIONS},
            lambda j: j)


class _Problem:
    """The multiple-shooting least-squares problem over stretches of log (one per log), its Jacobian per segment."""

    def __init__(self, facts: PlantParams, sigma: np.ndarray, commands: np.ndarray, readings: np.ndarray,
                 wiring: rig.Wiring, stride: int = 1, layout: list | None = None, padded: int = 0):
        """``readings`` (S, periods // stride + 1, 3): every ``stride``-th of the segments' readings, from the
        first; ``padded``: run as that many segments, the copies weighted out, so that a smaller problem runs the
        programs compiled for a larger one of the same segment's shape (the held-out predictions' heads)."""
        self.facts, self.sigma, self.wiring, self.stride = facts, jnp.asarray(sigma), wiring, stride
        self.layout = layout or []
        """(log, segment starts) of each log, for the segments' first guesses."""
        self.count = len(commands)
        self.used = np.repeat(np.asarray(readings)[:, :, 2:] > 0, 2, axis=2).reshape(-1)
        """Which residuals count (the rest are weighted out, the cart standing still)."""
        extra = max(0, padded - self.count)
        self._copies = np.zeros(extra, int)
        weighted_out = np.asarray(readings)[self._copies] * np.array([1.0, 1.0, 0.0])
        self.commands = jnp.asarray(np.concatenate([commands, np.asarray(commands)[self._copies]]))
        self.readings = jnp.asarray(np.concatenate([readings, weighted_out]))
        # the compiled programs depend on the facts only through what is not fitted: a fit, its refit and the
        # held-out predictions of the fitted rig and of the first guess share them
        static = {"facts": _unfitted(facts), "wiring": wiring, "stride": stride}
        self._linearised = partial(_linearised, **static)
        self._last: tuple = ()
        """(the point, its guess, residuals and Jacobian) of the last evaluation."""

    @classmethod
    def of(cls, parts: list[RigLog], facts: PlantParams, sigma: np.ndarray, seconds: float = SEGMENT,
           most: int = MAX_SEGMENTS) -> _Problem:
        """The problem over the segments of ``seconds`` of ``parts``, at most ``most`` of each (:func:`_segments`,
        :func:`segment_shape` at the fit's step: :func:`simulated`)."""
        steps = [simulated(part, facts.x_resolution, facts.track_limit) for part in parts]
        period = steps[0][0].period
        length, stride = segment_shape(period, seconds)
        cut = [(coarse, _segments(coarse, length, stuck, most)) for coarse, stuck in steps]
        cut = [(part, c) for part, c in cut if len(c[0])]
        if not cut:
            raise InvalidValue("the cart stands still all through the log: nothing to identify a rig from")
        return cls(facts, sigma, np.concatenate([c for _, (_, c, _) in cut]),
                   np.concatenate([r[:, ::stride] for _, (_, _, r) in cut]), log_wiring(facts, period), stride,
                   [(part, starts) for part, (starts, _, _) in cut])

    def segments_at(self) -> tuple:
        """(the log's index, the segment's first time stamp) of every segment."""
        return tuple((i, float(part.t[s])) for i, (part, starts) in enumerate(self.layout) for s in starts)

    @property
    def seconds(self) -> float:
        """The seconds of log its segments span."""
        return self.count * (self.commands.shape[1] - HISTORY) * self.wiring.dt


    def first_states(self, z) -> jnp.ndarray:
        """Every segment's first guess (:func:`_first_states`)."""
        return jnp.asarray(np.concatenate([_first_states(part, starts, z, self.facts) for part, starts in self.layout]))

    def split(self, v):
        n = len(PARAMETERS)
        return v[:n], v[n:].reshape(self.count, len(LOCAL_SCALE))

    def _padded(self, v, guess):
        z, offsets = self.split(v)
        if len(self._copies):  # a padded problem's copies start where their segment does
            offsets = np.concatenate([offsets, np.zeros((len(self._copies), offsets.shape[1]))])
            guess = jnp.concatenate([jnp.asarray(guess), jnp.asarray(guess)[self._copies]])
        return jnp.asarray(z), jnp.asarray(offsets), guess, self.commands, self.readings, self.sigma

    def linearised(self, v, guess) -> tuple[np.ndarray, sparse.csr_matrix]:
        """(residuals, Jacobian) at ``v``; the last point's kept, for ``least_squares`` asks for both there."""
        v, guess = np.asarray(v, float), np.asarray(guess, float)
        if not (self._last and np.array_equal(v, self._last[0]) and np.array_equal(guess, self._last[1])):
            r, jz, jl = (np.asarray(a)[:self.count] for a in self._linearised(*self._padded(v, guess)))
            self._last = (v.copy(), guess.copy(), r.reshape(-1), self._sparse(jz, jl))
        return self._last[2], self._last[3]

    def residuals(self, v, guess) -> np.ndarray:
        return self.linearised(v, guess)[0]

    def jacobian(self, v, guess) -> sparse.csr_matrix:
        return self.linearised(v, guess)[1]

    def _sparse(self, jz: np.ndarray, jl: np.ndarray) -> sparse.csr_matrix:
        """The block-sparse Jacobian: a segment's residuals see the rig's parameters and its own state only, so each
        row holds the n parameters' columns and its segment's 5."""
        segments, rows, n = jz.shape
        local = jl.shape[2]
        own = n + local * np.arange(segments)[:, None, None] + np.arange(local)  # (S, 1, 5): each segment's columns
        columns = np.concatenate([np.broadcast_to(np.arange(n), (segments, rows, n)),
                                  np.broadcast_to(own, (segments, rows, local))], axis=2)
        data = np.concatenate([jz, jl], axis=2)
        width = n + local
        return sparse.csr_matrix((data.reshape(-1), columns.reshape(-1), np.arange(0, segments * rows * width + 1,
                                                                                    width)),
                                 shape=(segments * rows, n + local * segments))


def _solve(problem: _Problem, z0: np.ndarray, guess, bounds: tuple, free: np.ndarray | None = None,
           tolerance: float = 1e-8):
    """The least-squares solution from the rig's scaled parameters ``z0`` and every segment's state at its first
    guess: of the rig's parameters those where ``free`` is true vary (None: all; none: the segments' states alone);
    ``bounds``: the parameters' (lower, upper), unscaled; ``tolerance``: ``least_squares``'s ``ftol``."""
    n, locals_ = len(PARAMETERS), problem.count * len(LOCAL_SCALE)
    lower, upper = bounds
    lo = np.concatenate([lower / SCALE, np.full(locals_, -np.inf)])
    hi = np.concatenate([upper / SCALE, np.full(locals_, np.inf)])
    v0 = np.concatenate([z0, np.zeros(locals_)])
    v0[:n] = np.clip(v0[:n], lo[:n], hi[:n])
    varied = np.concatenate([np.ones(n, bool) if free is None else free, np.ones(locals_, bool)])

    def whole(w):
        v = v0.copy()
        v[varied] = w
        return v

    options, form = _solver(int(varied.sum()), bool(varied[:n].any()))
    options["ftol"] = tolerance
    if options["method"] != "lm":
        options["bounds"] = (lo[varied], hi[varied])
    out = least_squares(lambda w: problem.residuals(whole(w), guess), v0[varied],
                        jac=lambda w: form(problem.jacobian(whole(w), guess)[:, varied]), **options)
    return whole(out.x), out


def _effective_share(r: np.ndarray, used: np.ndarray, count: int) -> float:
    """n_eff / n for residuals correlated in time (lag-1 autocorrelation rho within each segment and channel, over
    the residuals that count): (1 - rho) / (1 + rho), at most 1."""
    per, on = r.reshape(count, -1, 2), used.reshape(count, -1, 2)
    both = on[:, 1:, :] & on[:, :-1, :]
    a, b = per[:, 1:, :][both], per[:, :-1, :][both]
    rho = float(np.clip(np.dot(a, b) / max(np.dot(b, b), 1e-300), 0.0, 0.99))
    return (1 - rho) / (1 + rho)


FEEDBACK = 0.8
"""R^2 of the command on the state above which a log's command is taken as the state's feedback."""


def _checked_logs(logs, facts, guess, known, command_gain, command_limit, progress) -> list[RigLog]:
    """:func:`identify`'s arguments checked at its door, each refused in one line naming it (its logs as a list)."""
    many = [logs] if isinstance(logs, RigLog) else list(logs) if isinstance(logs, (list, tuple)) else None
    if not many or not all(isinstance(log, RigLog) for log in many):
        raise InvalidValue(f"logs must be a RigLog or a list of them (invpend.identify.log.read_log), got "
                           f"{shown(logs)}")
    for name, value in (("facts", facts), ("guess", guess)):
        if not isinstance(value, PlantParams) and not (name == "guess" and value is None):
            raise InvalidValue(f"{name} must be a PlantParams, got {shown(value)}")
    if isinstance(known, str) or not isinstance(known, (tuple, list)) or any(n not in FITTED for n in known):
        raise InvalidValue(f"known must be a tuple of fitted parameters' names ({', '.join(FITTED)}), got "
                           f"{shown(known)}")
    for name, value in (("command_gain", command_gain), ("command_limit", command_limit)):
        if value is not None and not (is_real(value) and math.isfinite(value) and value > 0):
            raise InvalidValue(f"{name} must be a positive number or None, got {shown(value)}")
    if progress is not None and not callable(progress):
        raise InvalidValue(f"progress must be a function of one line of text, got {shown(progress)}")
    check_gain_or_mass(command_gain, known)
    return many


@float64
def identify(logs: RigLog | list[RigLog], facts: PlantParams = PlantParams(), guess: PlantParams | None = None,
             known: tuple[str, ...] = (), command_gain: float | None = 1.0, command_limit: float | None = None,
             progress: Callable[[str], None] | None = None) -> Identification:
    """The rig's fitted parameters, their intervals and the held-out error.

    :param logs: the rig's log, or several (a two-stage identification's), as
        :func:`invpend.identify.log.read_log` gives them; the end of the last is held out
    :param facts: the rig's known parameters (the rail, the force limit, the encoders' resolutions); its fitted
        fields are the first guess where the log's equation-error estimate (:mod:`invpend.identify.regression`)
        gives none, unless ``guess`` is given
    :param guess: the first guess, taken as it is (a first fit's rig, say)
    :param known: fitted parameters that are facts here, held at their value in ``facts``
    :param command_gain: newtons per unit of the logs' command, a fact; None fits it, which needs a weighed mass in
        ``known`` (the motion alone scales the gain and the masses together)
    :param command_limit: the command's largest value in its own unit (1 for full PWM duty, the supply's volts): the
        rig's force limit is the gain times it, the fitted gain where it is fitted; None: ``facts.force_limit`` (N)
    :param progress: called with a line as each stage of the work begins
    """
    logs = _checked_logs(logs, facts, guess, known, command_gain, command_limit, progress)
    say = progress or (lambda line: None)
    facts, simulated_facts = _limited(facts, command_gain, command_limit)
    (parts, held), period = _fitted_and_held_out(logs), logs[-1].period
    say("the first guess: the log's equations of motion regressed on its smoothed derivatives")
    bounds = fit_bounds(facts.force_limit, problem_period(period))
    regression, first, guess = _first_guess(parts, facts, guess, known, command_gain, bounds)
    z0, free, gain0 = _start_point(logs, facts, guess, known, command_gain,
                                   regression.command_gain if "pole_mass" in first else None)
    segment = segment_seconds(parts, guess)
    problem, v, out, sigma = _fit_and_refit(parts, simulated_facts, _noise_floor(facts), z0, bounds, free, segment,
                                            say)
    values, (gain, offset, delay), intervals, identified = _found(v[:len(PARAMETERS)], out, problem, known,
                                                                  command_gain, free, bounds)
    plant = with_command_limit(facts.replace(**values), gain, command_limit)
    prior = guess.replace(**{k: getattr(facts, k) for k in known})
    # both at the fit's force limit, which they do not reach, so that the held-out part runs the fit's programs
    limit = {"force_limit": simulated_facts.force_limit}
    horizon = held_out_horizon(held, plant)
    say(f"the held-out check: the last {HELD_OUT:.0%} of the log predicted {horizon:.3g} s ahead")
    rms, curves = _held_out(held.averaged(rows_per_step(period)), (plant.replace(**limit), gain, offset, delay),
                            (prior.replace(**limit), gain0, 0.0, 0.0), sigma, problem, horizon)
    held_seconds, upright = len(held.t) * period, upright_share(parts)
    return Identification(
        plant=plant, values=values, intervals=intervals, identified=identified,
        fit_seconds=sum(log.seconds for log in logs) - held_seconds, held_out_seconds=held_seconds,
        held_out_rms=rms, held_out=curves,
        log_period=period, step=problem.wiring.dt, jitter=max(log.jitter for log in logs),
        used_seconds=problem.seconds, segments=problem.count, command_gain=gain, force_offset=offset,
        reading_delay=delay, segments_at=problem.segments_at(), segment_seconds=segment, held_out_horizon=horizon,
        upright=upright, feedback=regression.feedback, first_guess=first,
        notes=_notes(segment, horizon, upright, regression.feedback, first, guess))


def _first_guess(parts: list[RigLog], facts: PlantParams, guess: PlantParams | None, known: tuple[str, ...],
                 command_gain: float | None, bounds: tuple) -> tuple:
    """(the equation-error estimate, the values of it the fit starts from, the first guess): ``guess`` as it is
    where given, else the facts with the estimate's values that lie inside the fit's ``bounds``."""
    regression = _regression(parts, facts, known, command_gain)
    if guess is not None:
        return regression, {}, guess
    first = _usable_guess(regression, known, bounds)
    return regression, first, facts.replace(**first)


def _found(z: np.ndarray, out, problem: _Problem, known: tuple[str, ...], command_gain: float | None,
           free: np.ndarray, bounds: tuple) -> tuple:
    """(the plant's fitted values, the log's (gain, offset, delay), the intervals, which are identified) of the
    solution's scaled parameters ``z``."""
    values = {name: float(value) for name, value in
              _sharpest(_plant_values(z), problem.wiring).items() if name not in known}
    gain, offset, delay = (float(a) for a in _of_the_log(z))
    fitted = {**values, "force_offset": offset, "reading_delay": delay,
              **({"command_gain": gain} if command_gain is None else {})}
    intervals, identified = _intervals(out, problem, fitted, free, bounds[0],
                                       _clamped(fitted, z, bounds, problem.wiring))
    return values, (gain, offset, delay), intervals, identified


def _fitted_and_held_out(logs: list[RigLog]) -> tuple[list[RigLog], RigLog]:
    """(the logs' parts fitted, the last log's end held out: :data:`HELD_OUT` of it), refused in one line where the
    logs come at different periods, are too short or their command never changes."""
    last = logs[-1]
    period = last.period
    if any(not math.isclose(log.period, period, rel_tol=1e-6) for log in logs):
        raise InvalidValue(f"the logs come at different periods ({', '.join(f'{log.period:g}' for log in logs)} s); "
                           f"fit logs of one period together")
    steps = len(last.t)
    cut = int(round(steps * (1 - HELD_OUT)))
    if cut * period < 4 * SEGMENT or (steps - cut) * period < PREDICT[1] - 1e-9:
        raise InvalidValue(f"a log of {last.seconds:g} s is too short to fit and check a rig")
    if all(np.ptp(log.command) == 0.0 for log in logs):
        raise InvalidValue("the log's command never changes: nothing to identify a rig from")
    return [*logs[:-1], last.part(0, cut)], last.part(cut, steps)


def _regression(parts: list[RigLog], facts: PlantParams, known: tuple[str, ...], command_gain: float | None):
    """The equation-error estimate (:func:`~invpend.identify.regression.regress`) on the longest part fitted, its
    end stops' contacts and lost readings left out."""
    from invpend.identify.regression import regress

    longest = max(parts, key=lambda log: len(log.t))
    blocked = end_stop_contacts(longest, facts.track_limit)
    usable = np.ones(len(longest.t), bool)
    usable[:-1] &= ~blocked
    usable[1:] &= ~blocked
    if longest.lost is not None:
        usable &= ~longest.lost
    return regress(longest, facts, command_gain, known, usable)


def _usable_guess(regression, known: tuple[str, ...], bounds: tuple) -> dict[str, float]:
    """The regression's values that may start the fit: not facts, inside the fit's bounds."""
    lower, upper = (dict(zip(PARAMETERS, b, strict=True)) for b in bounds)
    return {k: float(v) for k, v in regression.values.items()
            if k in FITTED and k not in known and lower[k] < v < upper[k]}


def held_out_horizon(held: RigLog, plant: PlantParams) -> float:
    """How far, in s, each held-out prediction reaches past its head: the rest of :data:`PREDICT`'s second, or for
    a held-up pole (:data:`UPRIGHT`) at most :data:`HORIZON_SPAN` time constants of the fitted rig's unstable mode."""
    rest = PREDICT[1] - PREDICT[0]
    if upright_share([held]) < UPRIGHT:
        return rest
    return min(rest, HORIZON_SPAN / unstable_rate(plant))


def _notes(segment: float, horizon: float, upright: float, feedback: float, first: dict,
           guess: PlantParams) -> tuple[str, ...]:
    """:attr:`Identification.notes`."""
    notes = []
    if segment < SEGMENT:
        notes.append(f"the pole is up in {upright:.0%} of the log: segments of {segment:.3g} s, "
                     f"{SEGMENT_SPAN:g} time constants of the first guess's unstable mode (1/lambda "
                     f"{1 / unstable_rate(guess):.3g} s), so that no segment's simulation falls away from its log")
    if horizon < PREDICT[1] - PREDICT[0]:
        notes.append(f"the held-out check predicts {horizon:.3g} s ahead ({HORIZON_SPAN:g} time constants of the "
                     f"fitted rig's unstable mode), not {PREDICT[1] - PREDICT[0]:g} s: past that the held-up pole "
                     f"falls in any model")
    if feedback >= FEEDBACK:
        notes.append(f"the command is the state's feedback (R^2 {feedback:.2f}): the intervals assume the noise is "
                     f"independent of the command, which feedback breaks; an excitation added to the command (or "
                     f"played open loop) makes them trustworthy")
    if first:
        notes.append("first guess from the log's equations of motion: " +
                     ", ".join(f"{k} {v:.3g}" for k, v in first.items()))
    return tuple(notes)


def _limited(facts: PlantParams, command_gain: float | None, command_limit: float | None
             ) -> tuple[PlantParams, PlantParams]:
    """(the facts, with the force limit the gain times ``command_limit`` where both are given; the facts the fit
    simulates). A limit that follows a gain yet to be fitted never binds on the log's commands (all within it): the
    fit saturates nothing, as the rig did not."""
    if command_limit is None:
        return facts, facts
    if command_gain is not None:
        facts = with_command_limit(facts, command_gain, command_limit)
        return facts, facts
    return facts, facts.replace(force_limit=UNSATURATED)


def _fit_and_refit(parts: list[RigLog], facts: PlantParams, sigma: np.ndarray, z0: np.ndarray, bounds: tuple,
                   free: np.ndarray, segment: float = SEGMENT, say: Callable[[str], None] | None = None) -> tuple:
    """(the problem, its solution, scipy's result, the noise per channel): a fit at the noise floor ``sigma``, then a
    refit from it with the residuals' own size per channel as the noise, which the curvature needs."""
    say = say or (lambda line: None)
    problem = _Problem.of(parts, facts, sigma, segment)
    say(f"the fit: {problem.count} segments of {segment:.3g} s, {int(free.sum())} parameters")
    first = problem.first_states(z0)
    # the delay waits for the refit: freed from the start it trades places with the actuator's lag, and a poor first
    # guess then settles where both are wrong (the shared real log: a lag of 0.25 s)
    undelayed = free & (np.array(PARAMETERS) != "reading_delay")
    v, out = _solve(problem, z0, first, bounds, free=undelayed, tolerance=FIRST_TOLERANCE)
    r = out.fun.reshape(problem.count, -1, 2)
    used = problem.used.reshape(problem.count, -1, 2)
    sigma = sigma * np.sqrt(np.maximum(np.sum(r**2, axis=(0, 1)) / np.maximum(np.sum(used, axis=(0, 1)), 1), 1e-6))
    problem = _Problem.of(parts, facts, sigma, segment)
    say("the refit, each channel weighted by its residuals, the reading delay freed")
    n = len(PARAMETERS)
    v, out = _solve(problem, v[:n], first + jnp.asarray(v[n:].reshape(problem.count, -1) * LOCAL_SCALE), bounds,
                    free=free)
    return problem, v, out, sigma


def _start_point(logs: list[RigLog], facts: PlantParams, guess: PlantParams, known: tuple[str, ...],
                 command_gain: float | None, gain_guess: float | None = None) -> tuple:
    """(the scaled first guess, which parameters are free, the first guess of the gain: ``gain_guess`` where given,
    else where the largest command gives the force limit)."""
    limit = facts.force_limit
    if command_gain is not None:
        gain0 = command_gain
    elif gain_guess is not None and math.isfinite(gain_guess) and gain_guess > 0:
        gain0 = gain_guess
    else:  # where the largest command gives the force limit
        gain0 = limit / max(float(np.max(np.abs(log.command))) for log in logs)
    z0 = np.array([getattr(guess, name) for name in FITTED] + [gain0, 0.0, 0.0]) / SCALE
    free = np.array([name not in known for name in FITTED] + [command_gain is None, True, True])
    return z0, free, gain0


def fit_bounds(force_limit: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The fit's (lower, upper) bounds of every parameter (:data:`~invpend.identify.parameters.TABLE`'s, a share
    of the ``force_limit`` where it says so, the reading delay's :data:`HISTORY` fit steps of ``period``)."""

    def at(row, bound: float) -> float:
        if row.bounds_in == FORCE:
            return bound * force_limit
        return HISTORY * period if row.bounds_in == DELAY and bound == math.inf else bound

    rows = [ROWS[name] for name in PARAMETERS]
    return np.array([at(row, row.lower) for row in rows]), np.array([at(row, row.upper) for row in rows])


PHYSICAL_ZERO = tuple(name for name in PARAMETERS if ROWS[name].physical_zero)
"""The fitted parameters whose lower bound, zero, is the physics' own: none of it. The others' bounds are the
fit's (a mass of 10 g, a dry friction's speed RK4 resolves)."""


def _clamped(values: dict[str, float], z: np.ndarray, bounds: tuple, wiring: rig.Wiring) -> set[str]:
    """The fitted parameters that ended on a bound of the fit's rather than of the physics (:data:`PHYSICAL_ZERO`):
    the log says only that the value lies beyond it, so they cannot be identified."""
    scaled = z * SCALE
    lower, upper = bounds
    floor = _sharpest({**_plant_values(z), "coulomb_speed": 0.0}, wiring)["coulomb_speed"]
    out = set()
    for i, name in enumerate(PARAMETERS):
        if name not in values:
            continue
        low = max(lower[i], floor) if name == "coulomb_speed" else lower[i]
        at_low = name not in PHYSICAL_ZERO and values[name] <= low + 1e-3 * abs(low)
        if at_low or scaled[i] >= upper[i] - 1e-3 * abs(upper[i]):
            out.add(name)
    return out


def _intervals(out, problem: _Problem, values: dict[str, float], free: np.ndarray, lower: np.ndarray,
               clamped: frozenset[str] | set[str] = frozenset()):
    n = int(free.sum())
    names = [name for name, f in zip(PARAMETERS, free, strict=True) if f]
    scale = SCALE[free]
    jac, r = out.jac.toarray() if sparse.issparse(out.jac) else out.jac, out.fun
    dof = max(int(problem.used.sum()) - jac.shape[1], 1)
    s2 = float(np.dot(r, r)) / dof / _effective_share(r, problem.used, problem.count)
    u, sv, vt = np.linalg.svd(jac, full_matrices=False)
    keep = sv > sv[0] * 1e-10
    inv = (vt[keep].T / sv[keep] ** 2) @ vt[keep]
    unseen = ~np.isclose(np.sum(vt[keep][:, :n] ** 2, axis=0), 1.0, atol=1e-6)  # a direction the log cannot see
    std = np.sqrt(np.maximum(np.diag(inv)[:n] * s2, 0.0)) * scale
    std = np.where(unseen, np.inf, std)  # partly in a direction the log cannot see: no interval from it
    intervals, identified = {}, {}
    lower = lower[free]
    for i, name in enumerate(names):
        value, half = values[name], 1.96 * float(std[i])
        # no lower than the fit's own bound: a dry friction's speed of zero is no plant at all
        bottom = min(float(lower[i]), value)
        intervals[name] = (max(value - half, bottom), value + half) if math.isfinite(half) else (bottom, math.inf)
        kind, size = ROWS[name].identified_within
        identified[name] = 0 < half <= (size * value if kind == "relative" else size) and name not in clamped
        if name in clamped:  # the truth lies beyond the bound: the interval reaches past it, the curvature is moot
            low_side = value <= float(lower[i]) * 1.001 or name == "coulomb_speed"
            intervals[name] = (0.0, max(value + half, value * 2)) if low_side else (value - half, math.inf)
    return intervals, identified


UNSATURATED = 1e6
"""N: the force limit of a fit whose limit follows its fitted gain (``command_limit``): beyond any command's."""
MAX_PREDICTIONS = 16
"""The most seconds of the held-out part predicted, spread evenly over it."""


def _held_out(held: RigLog, fitted: tuple, prior: tuple, sigma, like: _Problem,
              horizon: float = PREDICT[1] - PREDICT[0]) -> tuple[dict, dict]:
    """Predict each window of ``held`` (at most :data:`MAX_PREDICTIONS`, spread evenly) ``horizon`` s on from a state
    fitted to its first 0.2 s, with the fitted rig and the prior, each (plant, command gain, force offset, reading
    delay); the heads are fitted by the programs compiled for the problem ``like`` where they fit its shape, and the
    windows predicted in numpy (compiling is a third of a fit's time: a program for a few windows costs more than
    stepping them)."""
    period = held.period
    fit_n, length = (int(round(s / period)) for s in (PREDICT[0], PREDICT[0] + horizon))
    # the fit's own stride where the head still compares 5 readings or more: the fit's programs then serve it
    stride = like.stride if fit_n >= 5 * like.stride else max(1, math.ceil(fit_n / 10))
    fit_n = stride * max(1, fit_n // stride)
    wiring = log_wiring(fitted[0], period)
    rms, curves = {}, {"t": held.t, "x": held.x, "theta": held.theta}
    starts = np.arange(0, len(held.t) - length + 1, length)
    if len(starts) > MAX_PREDICTIONS:
        starts = starts[np.round(np.linspace(0, len(starts) - 1, MAX_PREDICTIONS)).astype(int)]
    commands = np.stack([with_history(held.command, s, length - 1) for s in starts])
    # a head as long as the fit's segments, weighted out after its first fit_n periods, runs the fit's programs
    periods = like.commands.shape[1] - HISTORY
    shared = like.stride == stride and fit_n <= periods < length and len(starts) <= like.count
    span = periods if shared else fit_n
    for label, (p, *of_the_log) in (("", fitted), ("_prior", prior)):
        z = np.array([getattr(p, name) for name in FITTED] + of_the_log) / SCALE
        predicted = np.full((len(held.t), 2), np.nan)
        heads = [np.stack([held.x[s:s + span + 1], held.theta[s:s + span + 1], np.arange(span + 1) <= fit_n],
                          1)[::stride] for s in starts]
        head = _Problem(p, sigma, np.stack([with_history(held.command, s, span) for s in starts]), np.stack(heads),
                        wiring, stride, padded=like.count if shared else 0)
        first = jnp.asarray(_first_states(held, starts, z, p))
        unbounded = np.full(len(PARAMETERS), np.inf)
        v, _ = _solve(head, z, first, (-unbounded, unbounded), free=np.zeros(len(PARAMETERS), bool))
        states = np.asarray(first) + v[len(PARAMETERS):].reshape(len(starts), -1) * LOCAL_SCALE
        runs = _simulated_in_numpy(z, states, commands, _unfitted(p), wiring)
        for s, positions in zip(starts, np.asarray(runs), strict=True):
            predicted[s + fit_n:s + length] = positions[fit_n:]
        seen = ~np.isnan(predicted[:, 0]) & (True if held.lost is None else ~held.lost)
        rms["x" + label] = float(np.sqrt(np.mean((predicted[seen, 0] - held.x[seen]) ** 2)))
        rms["theta" + label] = float(np.sqrt(np.mean((predicted[seen, 1] - held.theta[seen]) ** 2)))
        if not label:
            curves["x_fit"], curves["theta_fit"] = predicted[:, 0], predicted[:, 1]
    return rms, curves
