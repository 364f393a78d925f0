"""Closed-loop simulation of any controller, and the paper's metrics (``docs/task.md``, "Metrics").

Metrics, all computed from a :class:`Trajectory`:

- **swing-up time** ``t_b``: the first sample time from which |wrap(theta)| < 0.2 rad holds at every
  later sample to the end; NaN if the pole does not end up balanced. The *balance phase* is t >= t_b.
- **max |x_dot|, |theta|, |theta_dot|** ("fluctuation range") and **max |x|**: largest absolute values
  over the balance phase.
- **recovery time** (only with pulses): for each pulse onset inside the balance phase, the window up
  to the next onset (or the end). theta_before is the mean of theta over the 0.5 s before the onset,
  and the deviation is |theta - theta_before|. The band is the largest of 10 % of the pulse's peak
  deviation in its window, 3 x the RMS deviation over those 0.5 s (the residual motion the controller
  had anyway), and 1e-3 rad. The recovery time runs from the onset to the first sample from which the
  deviation stays inside the band to the window's end. A pulse after which it does not settle is
  *censored* (NaN in ``recovery_times``: "more than the window"). ``recovery_time`` is the mean over the
  pulses that settled, ``recovery_settled`` their number, ``recovery_pulses`` the number of pulses.
- **RMS force**: root mean square of the applied (saturated) controller force over the whole run.
- **settled maxima** (``settled_max_abs_*``, ours): the same maxima over t >= 5 s (the pulse's
  phase delay) when the pole is balanced by then. The balance phase of a swing-up starts the moment |theta|
  drops below 0.2 rad, so its maxima include the catch; the paper's figures describe the settled response
  "under the influence" of the disturbance, which these measure.
- **recovery time in a band of the peak** (``recovery_time_2pct``, ``recovery_time_10pct``): the first
  definitions, kept beside it: |theta| itself must stay within 2 % (10 %) of that pulse's peak |theta|
  (at least 1e-3 rad); NaN where it does not before the next pulse. Every controller keeps a small
  residual motion, so these are rarely reached on this non-minimum-phase plant.
- **left track**: whether |x| ever exceeded the track limit.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from invpend.envs.task import BALANCE_ANGLE, behavioural_success, off_track, wrap_angle
from invpend.envs.task import balance_start as _balance_index
from invpend.evaluation.simulate import Trajectory
from invpend.rig.params import CONTROL_PERIOD

RECOVERY_FRACTION = 0.02
"""The strict recovery band: |theta| within this fraction of the pulse's peak (``recovery_time_2pct``)."""
PEAK_BANDS = (RECOVERY_FRACTION, 0.10)
"""The fractions of the peak of the first recovery definitions, kept beside the residual one."""
RECOVERY_FLOOR = 1e-3
"""The narrowest recovery band (rad)."""
RESIDUAL_BAND = 0.10
"""The recovery band: at least this fraction of the pulse's peak deviation ..."""
RESIDUAL_RMS = 3.0
"""... and at least this many RMS of the deviation before the pulse."""
RESIDUAL_BEFORE = 0.5
"""Seconds before a pulse over which theta_before and the residual RMS are measured."""
SETTLED_FROM = 5.0
"""Settled maxima are taken over t >= this (s): the pulse train's start, after any swing-up's catch."""

def balance_start(theta_wrapped: np.ndarray, angle: float = BALANCE_ANGLE) -> int | None:
    """Index of the first sample from which |theta| < angle holds to the end, or None."""
    first = int(_balance_index(np.asarray(theta_wrapped), angle))
    return first if first < len(theta_wrapped) else None


def _pulse_windows(t: np.ndarray, onsets: np.ndarray, start: float) -> Iterator[tuple[float, np.ndarray]]:
    """(onset, mask of the samples from it to the next onset or the end) for each pulse at or after ``start``."""
    onsets = np.asarray(onsets)
    for i, onset in enumerate(onsets):
        if onset < start - 1e-9 or onset > t[-1]:
            continue
        end = onsets[i + 1] if i + 1 < len(onsets) else math.inf
        window = (t >= onset - 1e-9) & (t < end - 1e-9)
        if np.any(window):
            yield float(onset), window


def _settling_time(tw: np.ndarray, dev: np.ndarray, band: float, onset: float) -> float:
    """Time from ``onset`` until ``dev`` stays within ``band`` to the window's end; NaN if it never does."""
    outside = np.nonzero(dev > band)[0]
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(dev) - 1:
        return float("nan")  # censored: still outside when the window ends
    return float(tw[outside[-1] + 1] - onset)


def recovery_times(t: np.ndarray, theta: np.ndarray, onsets: np.ndarray, start: float,
                   fraction: float = RECOVERY_FRACTION) -> list[float]:
    """Per-pulse recovery time in a band of ``fraction`` of the pulse's peak |theta| (the first definitions,
    see the module doc), for onsets at or after ``start``."""
    out = []
    for onset, window in _pulse_windows(t, onsets, start):
        dev = np.abs(theta[window])
        out.append(_settling_time(t[window], dev, max(fraction * float(dev.max()), RECOVERY_FLOOR), onset))
    return out


def residual_recovery_times(t: np.ndarray, theta: np.ndarray, onsets: np.ndarray, start: float) -> list[float]:
    """Per-pulse recovery time relative to the residual motion before the pulse (see the module doc), for
    onsets at or after ``start``; NaN for a pulse after which theta does not settle within its window."""
    out = []
    for onset, window in _pulse_windows(t, onsets, start):
        before = (t >= onset - RESIDUAL_BEFORE - 1e-9) & (t < onset - 1e-9)
        if not np.any(before):
            continue
        level = float(np.mean(theta[before]))
        residual = float(np.sqrt(np.mean((theta[before] - level) ** 2)))
        dev = np.abs(theta[window] - level)
        band = max(RESIDUAL_BAND * float(dev.max()), RESIDUAL_RMS * residual, RECOVERY_FLOOR)
        out.append(_settling_time(t[window], dev, band, onset))
    return out


def _recovery(traj: Trajectory, theta: np.ndarray, start: float) -> dict:
    rec = residual_recovery_times(traj.t, theta, traj.pulse_onsets, start)
    settled = [r for r in rec if math.isfinite(r)]
    bands = {f"recovery_time_{round(f * 100)}pct": recovery_times(traj.t, theta, traj.pulse_onsets, start, f)
             for f in PEAK_BANDS}
    return {
        "recovery_times": rec,
        "recovery_time": float(np.mean(settled)) if settled else float("nan"),
        "recovery_settled": len(settled),
        "recovery_pulses": len(rec),
        **{k: float(np.mean(v)) if v else float("nan") for k, v in bands.items()},
    }


NAN = float("nan")


@dataclass(frozen=True)
class Metrics:
    """The closed-loop metrics of one run (the module doc and ``docs/task.md`` define them). The fields are the
    columns, in the report's order: :data:`METRICS` names them and :data:`TABLED` those that are one number;
    ``m[name]`` reads a field by name, for the tables' loops over columns."""

    balanced: bool
    """A balance phase starts and the cart never leaves the track."""
    swing_up_time: float = NAN
    """The first time from which |theta| < the balance angle holds to the end (s)."""
    max_abs_x_dot: float = NAN
    """Max |x_dot| over the balance phase (m/s)."""
    max_abs_theta: float = NAN
    """Max |theta| over the balance phase (rad)."""
    max_abs_theta_dot: float = NAN
    """Max |theta_dot| over the balance phase (rad/s)."""
    max_abs_x: float = NAN
    """Max |x| over the balance phase (m)."""
    recovery_time: float = NAN
    """Mean over the pulses that settled of the time to settle in the recovery band (s)."""
    recovery_settled: int = 0
    """Pulses that settled."""
    recovery_pulses: int = 0
    """Pulses in the balance phase."""
    rms_force: float = NAN
    """RMS of the applied force over the run (N)."""
    settled_max_abs_x_dot: float = NAN
    """Max |x_dot| over t >= 5 s (m/s)."""
    settled_max_abs_theta: float = NAN
    """Max |theta| over t >= 5 s (rad)."""
    settled_max_abs_theta_dot: float = NAN
    """Max |theta_dot| over t >= 5 s (rad/s)."""
    recovery_time_2pct: float = NAN
    """Mean time until |theta| stays within 2 % of the pulse's peak (s)."""
    recovery_time_10pct: float = NAN
    """Mean time until |theta| stays within 10 % of the pulse's peak (s)."""
    recovery_times: list = field(default_factory=list)
    """Each pulse's recovery time, NaN where it did not settle."""
    left_track: bool = False
    """The cart left the track at some sample."""
    run_max_abs_x: float = NAN
    """Max |x| over the whole run, the swing-up included (m): what the rail must hold."""

    def __getitem__(self, name: str) -> Any:
        return getattr(self, name)

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in METRICS}


METRICS = tuple(f.name for f in fields(Metrics))
"""Every metric's name, in the report's order."""
TABLED = tuple(name for name in METRICS if name not in ("recovery_times", "left_track", "run_max_abs_x"))
"""The metrics that are one number each, the columns of the report's controller table."""


def metrics(traj: Trajectory) -> Metrics:
    """The metrics of one run (see the module doc for their definitions)."""
    theta = wrap_angle(traj.states[:, 2])
    x, x_dot, theta_dot = traj.states[:, 0], traj.states[:, 1], traj.states[:, 3]
    applied = traj.force[np.isfinite(traj.force)]
    left_track = bool(np.any(off_track(x, traj.track_limit)))
    start = balance_start(theta)
    # what a run without a balance phase has; the dataclass's defaults (NaN, no pulses) give the rest
    result = {
        "balanced": start is not None and not left_track,
        "rms_force": float(np.sqrt(np.mean(applied**2))) if len(applied) else NAN,
        "left_track": left_track,
        "run_max_abs_x": float(np.max(np.abs(x))),
    }
    if start is not None:
        sl = slice(start, None)
        result.update(
            swing_up_time=float(traj.t[start]),
            max_abs_x_dot=float(np.max(np.abs(x_dot[sl]))),
            max_abs_theta=float(np.max(np.abs(theta[sl]))),
            max_abs_theta_dot=float(np.max(np.abs(theta_dot[sl]))),
            max_abs_x=float(np.max(np.abs(x[sl]))),
        )
        if len(traj.pulse_onsets):
            result.update(_recovery(traj, theta, float(traj.t[start])))
        settled = traj.t >= SETTLED_FROM - 1e-9
        if traj.t[start] <= SETTLED_FROM + 1e-9 and np.any(settled):
            result.update(
                settled_max_abs_x_dot=float(np.max(np.abs(x_dot[settled]))),
                settled_max_abs_theta=float(np.max(np.abs(theta[settled]))),
                settled_max_abs_theta_dot=float(np.max(np.abs(theta_dot[settled]))),
            )
    return Metrics(**result)  # type: ignore[arg-type]  # the fields named and typed above


def held_metrics(states: np.ndarray, track_limits: np.ndarray, dt: float = CONTROL_PERIOD) -> dict[str, np.ndarray]:
    """For a batch of runs (states (runs, steps + 1, 4) from t = 0, one every control period ``dt``): held (never
    off the track, balanced within 0.2 rad by 5 s and to the end: the behavioural success), swing-up time (the
    balance phase's start) and the settled max |theta| over t >= 5 s (the last sample of a shorter run; NaN where
    not held)."""
    n = states.shape[1]
    t = np.arange(n) * dt
    theta = wrap_angle(states[:, :, 2])
    off = np.any(off_track(states[:, :, 0], np.asarray(track_limits)[:, None]), axis=1)
    start = np.array([int(_balance_index(th)) for th in theta])
    balanced = (start < n) & ~off
    held = np.array([bool(behavioural_success(s, limit, dt=dt)) for s, limit in zip(states, track_limits, strict=True)])
    settled = t >= min(SETTLED_FROM, t[-1]) - 1e-9
    swing_up = np.where(balanced, t[np.minimum(start, n - 1)], np.nan)
    late = np.where(held, np.max(np.abs(theta[:, settled]), axis=1), np.nan)
    return {"held": held, "swing_up_time": swing_up, "settled_max_abs_theta": late}
