"""``invpend run``'s work, as a library call: a rig file, a link, and a controller or a signal to play, to a logged
run (:func:`run`)."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from invpend.deploy.link import open_link
from invpend.deploy.loop import RunResult, connect, drive, real_time, settle
from invpend.deploy.supervisor import Supervisor
from invpend.errors import InvalidValue
from invpend.host.files import read_lines
from invpend.rig.rigfile import RigFile

__all__ = ["read_signal", "run", "signal_force"]


def read_signal(path: str | Path, period: float, limit: float, unit: str) -> np.ndarray:
    """The commands of a signal ``invpend excite`` wrote (``t,command``, the rig's unit), checked against the rig: one
    row a control period, none beyond its command's limit."""
    try:
        rows = list(csv.reader(read_lines(path, "signal")))
    except csv.Error as e:
        raise InvalidValue(f"signal {path} is not a CSV text file: {e}") from None
    if not rows or [c.strip() for c in rows[0]][:2] != ["t", "command"]:
        raise InvalidValue(f"signal {path} must start with the header t,command")
    try:
        values = np.array([[float(c) for c in row[:2]] for row in rows[1:] if row], dtype=float).reshape(-1, 2)
    except ValueError:
        raise InvalidValue(f"signal {path} holds a cell that is not a number") from None
    if len(values) < 2 or not np.all(np.isfinite(values)):
        raise InvalidValue(f"signal {path} needs at least two rows of finite numbers")
    gaps = np.diff(values[:, 0])
    if not np.allclose(gaps, period, rtol=1e-3, atol=1e-7):
        raise InvalidValue(f"signal {path} has rows {np.median(gaps) * 1000:g} ms apart; the rig's period is "
                           f"{period * 1000:g} ms (excite it with --set control_period={period:g})")
    peak = float(np.max(np.abs(values[:, 1])))
    if peak > limit * (1 + 1e-9):
        raise InvalidValue(f"signal {path} commands {peak:g} {unit}, beyond the rig's limit of {limit:g} {unit}")
    return values[:, 1]


def signal_force(commands: np.ndarray, gain: float) -> Callable[[int, float, np.ndarray], float]:
    """The force of a signal played open loop: its k-th command, then zero."""
    return lambda k, t, state: float(commands[k]) * gain if k < len(commands) else 0.0


def run(rig: RigFile, link_spec: str, duration: float, log: str | Path, controller: str | None = None,
        play: str | Path | None = None, guard: bool = True, progress=None, announce=None,
        realtime: bool = False) -> RunResult:
    """Connect to the rig on ``link_spec``, check its hello against ``rig``, wait for the pole to hang still, then
    drive it for ``duration`` s with ``controller`` (a name of the registry, ``policy:DIR`` or ``onnx:FILE``, designed
    on the rig file's plant) or the signal ``play``, logging to ``log``. ``announce(notes)`` is told what the hello
    left open before the run starts. ``realtime``: the calling thread runs the loop at real-time priority
    (:func:`~invpend.deploy.loop.realtime`), its own scheduling given back after."""
    if (controller is None) == (play is None):
        raise InvalidValue("give a controller or a signal to play, one of them")
    if not (math.isfinite(duration) and 0 < duration <= 3600):
        raise InvalidValue(f"--duration must be from 0 to 3600 s, got {duration:g}")
    plant, scale = rig.plant, rig.command
    if play is not None:
        commands = read_signal(play, plant.control_period, scale.limit(plant), scale.unit)
        force = signal_force(commands, scale.gain)
    else:
        from invpend.controllers.registry import make_controller

        law = make_controller(controller, plant)  # type: ignore[arg-type]  # not None here
        law.reset()
        force = lambda k, t, state: law(t, state)  # noqa: E731
    link = open_link(link_spec)
    try:
        hello, notes = connect(link, rig, link_spec)
        if announce is not None:
            announce(notes)
        offset = settle(link, hello)
        with real_time(realtime) as refused:
            if refused and announce is not None:
                announce([refused])
            result = drive(link, hello, Supervisor(plant, scale, guard), force, duration, log, offset, progress)
        result.notes = notes
        return result
    finally:
        link.close()
