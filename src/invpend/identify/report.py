"""What ``invpend identify`` writes and shows: the rig file, the fit's table and the held-out figure."""

from __future__ import annotations

import math
from pathlib import Path

from invpend.identify.fit import PARAMETERS, Identification
from invpend.rig.rigfile import CommandScale, RigFile

__all__ = ["plot_fit", "rig_file", "summary"]


def rig_file(result: Identification, log_path: str, facts: tuple[str, ...], command_gain: float | None = 1.0,
             theta_offsets: list[float] | None = None, command_limit: float | None = None,
             command_unit: str = "N") -> RigFile:
    """The rig file of ``result``: the fitted values, their intervals, which the log pinned down, and the facts
    (``command_limit``: the force limit was given in the command's unit)."""
    rms = result.held_out_rms
    fit = {"log": str(log_path), "log_period_s": result.log_period, "fit_step_s": result.step,
           "log_jitter": result.jitter,
           "command_gain_n_per_unit": result.command_gain, "command_gain_fitted": command_gain is None,
           "force_offset_n": result.force_offset, "reading_delay_s": result.reading_delay,
           "theta_offset_rad": list(theta_offsets or [0.0]),
           **({"command_limit": command_limit} if command_limit is not None else {}),
           "segments": result.segments,
           "segments_start_s": [round(t, 4) for _, t in result.segments_at],
           "seconds_in_segments": result.used_seconds,
           "seconds_fitted": result.fit_seconds, "seconds_held_out": result.held_out_seconds,
           "held_out_rms_x_m": rms["x"], "held_out_rms_theta_rad": rms["theta"],
           "prior_rms_x_m": rms["x_prior"], "prior_rms_theta_rad": rms["theta_prior"],
           "held_out_horizon_s": result.held_out_horizon, "segment_s": result.segment_seconds,
           "upright_share": result.upright, "command_feedback_r2": result.feedback,
           "first_guess": dict(result.first_guess), "notes": list(result.notes)}
    values = {k: _round(v) for k, v in result.values.items()}
    intervals = {k: (min(_round(lo), values[k]), max(_round(hi), values[k])) for k, (lo, hi) in result.intervals.items()
                 if k in values and math.isfinite(lo) and math.isfinite(hi)}
    identified = {k: v for k, v in result.identified.items() if k in values}
    scale = CommandScale(command_unit, result.command_gain if command_unit != "N" else 1.0)
    return RigFile(result.plant.replace(**values), intervals, identified, facts, fit, scale)


def _round(value: float) -> float:
    """Six significant digits: what a fit from a log resolves, and a rig file a person can read."""
    return float(f"{value:.6g}")


def summary(result: Identification) -> list[dict]:
    """One row per fitted parameter (the plant's, then the log's: its command's gain where fitted, its force
    offset): its value, 95 % interval and whether the log identified it."""
    values = {**result.values, "command_gain": result.command_gain, "force_offset": result.force_offset,
              "reading_delay": result.reading_delay}
    return [{"parameter": name, "value": values[name], "low": result.intervals[name][0],
             "high": result.intervals[name][1], "identified": result.identified[name]}
            for name in PARAMETERS if name in result.intervals]


def plot_fit(result: Identification, path: str | Path) -> None:
    """The held-out part of the log beside the fitted rig's prediction, x and theta against time."""
    from matplotlib.figure import Figure  # the object API: no pyplot state, no backend chosen

    curves = result.held_out
    fig = Figure(figsize=(8, 5))
    axes = fig.subplots(2, 1, sharex=True)
    rms = result.held_out_rms
    for ax, key, unit in ((axes[0], "x", "m"), (axes[1], "theta", "rad")):
        ax.plot(curves["t"], curves[key], color="0.3", lw=1.2, label="logged (held out)")
        ax.plot(curves["t"], curves[f"{key}_fit"], color="C3", lw=1.0, ls="--",
                label=f"fitted rig, predicted (rms {rms[key]:.2g} {unit}; first guess {rms[key + '_prior']:.2g})")
        ax.set_ylabel(f"{key} ({unit})")
        ax.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("t (s)")
    fig.suptitle(f"held-out log: each window predicted {result.held_out_horizon:.3g} s past its first 0.2 s",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
