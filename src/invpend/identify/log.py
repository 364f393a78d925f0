"""A rig's log: what a real rig gives, one row per period of its logging loop.

    t,command,x,theta
    0.00,0.0,0.0000,3.1416
    0.02,1.5,0.0000,3.1416

Columns after these four are the logging loop's own and are ignored, but for ``lost``: a row marked 1 there (by
``invpend run``: the link lost its reading) holds the command the rig held and no reading (``nan``), and the fit
goes around it.

Units s, m and rad (theta = 0 upright, pi hanging, as everywhere in invpend); the command in newtons, or in the rig's
own unit (volts, PWM duty) with its gain given (``command_gain``, newtons per unit). The command in a row acts from
its ``t`` to the next row's (held between rows); the encoders' readings are taken at ``t``, before it acts. No
velocities: a rig gives none.

The rows come at the log's own period, any from :data:`MIN_PERIOD` to :data:`MAX_PERIOD`: the median gap between
time stamps. Real-time loops jitter: gaps within :data:`JITTER` of the period are taken as one period (and
:attr:`RigLog.jitter` says how far they went). :func:`read_log` refuses, in one line, gaps beyond that (rows missing),
rows out of order, or a log too short.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from invpend.errors import InvalidValue, shown
from invpend.host.files import atomic_write, read_lines

COLUMNS = ("t", "command", "x", "theta")
MIN_SECONDS = 5.0
"""The shortest log :func:`read_log` takes: a few swings of the pole (about 1.3 s each) to fit on, and some held out."""
MIN_PERIOD, MAX_PERIOD = 5e-4, 0.05
"""The logs' periods taken, in s: 0.5 ms (2 kHz) to 50 ms (20 Hz)."""
JITTER = 0.05
"""How far a gap between rows may stray from the log's period, as a share of it: real-time loops are a few % off."""


class RigLog(NamedTuple):
    """A log's columns as float64 arrays, one entry per period of the log."""

    t: np.ndarray
    command: np.ndarray
    x: np.ndarray
    theta: np.ndarray
    lost: np.ndarray | None = None
    """Rows whose reading the link lost (their x and theta interpolated between their neighbours'), or None: none."""

    @property
    def period(self) -> float:
        """The log's period in s: the median gap between its time stamps (rounded to 0.1 us)."""
        return float(np.round(np.median(np.diff(self.t)), 7)) if len(self.t) > 1 else 0.0

    @property
    def jitter(self) -> float:
        """The largest gap's distance from the period, as a share of it."""
        period = self.period
        return float(np.max(np.abs(np.diff(self.t) - period)) / period) if period > 0 else 0.0

    @property
    def seconds(self) -> float:
        return len(self.t) * self.period

    def part(self, start: int, stop: int) -> RigLog:
        lost = None if self.lost is None else self.lost[start:stop]
        return RigLog(self.t[start:stop], self.command[start:stop], self.x[start:stop], self.theta[start:stop], lost)

    def averaged(self, rows: int) -> RigLog:
        """The log at ``rows`` times its period: every ``rows``-th reading, each with the mean of the ``rows`` commands
        held from it (over the longer period, the same impulse); a last window of fewer rows is dropped."""
        n = len(self.t) // rows * rows
        return RigLog(self.t[:n:rows], self.command[:n].reshape(-1, rows).mean(axis=1), self.x[:n:rows],
                      self.theta[:n:rows], None if self.lost is None else self.lost[:n:rows])

    def scaled(self, gain: float) -> RigLog:
        """The log with its command in newtons: the rig's unit times ``gain`` (N per unit)."""
        return self._replace(command=self.command * gain)


def read_log(path: str | Path, min_seconds: float = MIN_SECONDS) -> RigLog:
    """The log at ``path``, checked: the header, numbers in every cell, rows at one period from
    :data:`MIN_PERIOD` to :data:`MAX_PERIOD` (within :data:`JITTER`) with none missing, and at least ``min_seconds``
    of it."""
    lines = read_lines(path, "log")
    try:  # the csv module reads the header, and the rows where numpy cannot
        header = [c.strip() for c in next(csv.reader(lines[:1]), [])]
        if header[:len(COLUMNS)] != list(COLUMNS):
            raise InvalidValue(f"log {path} must start with the header {','.join(COLUMNS)}")
        marked = header.index("lost") if "lost" in header else None
        data, lost = _parsed(lines[1:], len(header), marked) or _parsed_row_by_row(lines, header, marked, str(path))
    except csv.Error as e:
        raise InvalidValue(f"log {path} is not a CSV text file: {e}") from None
    mask = _filled(data, lost, str(path))
    log = RigLog(data[:, 0], data[:, 1], data[:, 2], data[:, 3], mask)
    check_periods(log, str(path))
    if log.seconds < min_seconds:
        raise InvalidValue(f"log {path} holds {log.seconds:g} s; identification needs at least {min_seconds:g} s")
    return log


def _parsed(lines: list[str], width: int, marked: int | None) -> tuple[np.ndarray, np.ndarray] | None:
    """(the four columns, the rows marked lost) of the data ``lines``, read at once by numpy; None where any line
    needs a closer look (:func:`_parsed_row_by_row` then names it): a quote, an underscore (which Python's float
    reads, ``0_5`` as 5), a cell too many or too few, something not a number, a value not finite."""
    lines = [line for line in lines if line.strip()]
    if not lines or any(line.count(",") != width - 1 for line in lines):
        return None
    if any('"' in line or "_" in line for line in lines):  # where either is, only the first four cells matter
        if any('"' in cell or "_" in cell for line in lines for cell in line.split(",", len(COLUMNS))[:len(COLUMNS)]):
            return None
    try:
        data = np.loadtxt(lines, delimiter=",", usecols=range(len(COLUMNS)), dtype=np.float64, comments=None,
                          ndmin=2)
    except ValueError:
        return None
    if marked is None:
        lost = np.zeros(len(data), bool)
    else:
        lost = np.array([line.split(",")[marked].strip() == "1" for line in lines])
    finite = np.isfinite(data)
    if not (finite.all(axis=1) | (lost & finite[:, :2].all(axis=1))).all():
        return None
    return data, lost


def _parsed_row_by_row(lines: list[str], header: list[str], marked: int | None,
                       where: str) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_parsed` by the csv module, a row at a time, refusing the first row that does not read, by its line."""
    values, lost = [], []
    for line, row in enumerate(csv.reader(lines[1:]), start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise InvalidValue(f"log {where} line {line}: {len(row)} cells, expected {len(header)}")
        gone = marked is not None and row[marked].strip() == "1"
        try:
            if any("_" in cell for cell in row[:len(COLUMNS)]):
                raise ValueError("an underscore")
            numbers = [float(cell) for cell in row[:len(COLUMNS)]]
        except ValueError:
            raise InvalidValue(f"log {where} line {line}: {shown(row)} holds something that is not a number") from None
        if not all(math.isfinite(v) for v in (numbers[:2] if gone else numbers)):
            raise InvalidValue(f"log {where} line {line}: every cell must be finite, got {shown(row)}")
        values.append(numbers)
        lost.append(gone)
    return np.asarray(values, dtype=np.float64).reshape(-1, len(COLUMNS)), np.asarray(lost, bool)


def _filled(data: np.ndarray, lost: np.ndarray, where: str) -> np.ndarray | None:
    """Interpolate lost rows' x and theta (columns 2 and 3 of ``data``, in place) between the rows around them; the
    mask, or None where no row is lost."""
    if not lost.any():
        return None
    if lost.all():
        raise InvalidValue(f"log {where}: every row is marked lost")
    t, seen = data[:, 0], ~lost
    for column in (2, 3):
        data[lost, column] = np.interp(t[lost], t[seen], data[seen, column])
    return lost


def check_periods(log: RigLog, where: str) -> None:
    """One row every period of the log (within :data:`JITTER`), none missing, none repeated, the period within
    :data:`MIN_PERIOD` to :data:`MAX_PERIOD`."""
    if len(log.t) < 2:
        raise InvalidValue(f"log {where} has fewer than two rows")
    gaps = np.diff(log.t)
    back = np.flatnonzero(gaps <= 0)
    if back.size:
        i = int(back[0])
        raise InvalidValue(f"log {where}: rows out of order: t = {log.t[i + 1]:g} s follows t = {log.t[i]:g} s "
                           f"(the rows must be in time order, one per period)")
    period = log.period
    if not MIN_PERIOD <= period <= MAX_PERIOD:
        raise InvalidValue(f"log {where}: rows {period:g} s apart; invpend takes logs of {MIN_PERIOD * 1000:g} to "
                           f"{MAX_PERIOD * 1000:g} ms a row")
    bad = np.flatnonzero(np.abs(gaps - period) > JITTER * period)
    if bad.size:
        i = int(bad[0])
        gap = gaps[i]
        if gap > period and round(gap / period) >= 2 and abs(gap / period - round(gap / period)) < 2 * JITTER:
            raise InvalidValue(f"log {where}: {round(gap / period) - 1:.0f} rows missing after t = {log.t[i]:g} s "
                               f"(the log's period is {period:g} s)")
        raise InvalidValue(f"log {where}: rows {gap:g} s apart after t = {log.t[i]:g} s, where the log's period is "
                           f"{period:g} s: more than {JITTER:.0%} off (one row per period)")


def check_against(log: RigLog, facts, where: str, commands: bool = True, unit: str = "N",
                  limit: float | None = None) -> None:
    """The log agrees with the rig's facts (a :class:`~invpend.rig.params.PlantParams`), checked before any fit: no
    reading beyond the rail, no reading that moves by less than its encoder's count, and (``commands``) no command
    beyond the limit: ``limit`` in the command's ``unit``, else the force limit (the command in newtons). One line
    naming the first row that does not."""
    beyond = np.flatnonzero(np.abs(log.x) > facts.track_limit * (1 + 1e-9))
    if beyond.size:
        i = int(beyond[0])
        raise InvalidValue(f"log {where}: x = {log.x[i]:g} m at t = {log.t[i]:g} s is beyond the rail "
                           f"(track_limit {facts.track_limit:g} m): is the rail given right, or x in m?")
    for name, column, count in (("x", log.x, facts.x_resolution),
                                ("theta", log.theta, 2 * math.pi / facts.theta_counts)):
        steps = np.abs(np.diff(column))
        if log.lost is not None:  # a lost row's reading is interpolated, not counted
            steps[log.lost[:-1] | log.lost[1:]] = 0.0
        finer = np.flatnonzero((steps > 0) & (steps < 0.5 * count))
        if count > 0 and finer.size:
            i = int(finer[0])
            raise InvalidValue(f"log {where}: {name} moves by {steps[i]:.3g} after t = {log.t[i]:g} s, less than the "
                               f"given encoder's count ({count:.3g}): is the resolution given right?")
    bound = facts.force_limit if limit is None else limit
    over = np.flatnonzero(np.abs(log.command) > bound * (1 + 1e-9)) if commands else np.zeros(0, int)
    if len(over):
        i = int(over[0])
        what = "force limit" if limit is None else "command's limit"
        raise InvalidValue(f"log {where}: a command of {log.command[i]:g} {unit} at t = {log.t[i]:g} s is beyond the "
                           f"{what} ({bound:g} {unit}): is the limit given right, or the command's "
                           f"gain (--command-gain)?")


REST = 1.5
"""The seconds over which :func:`pole_zero` reads the hanging pole's centre: more than one swing of a rig's pole (about
1 s), the cart not accelerating (within a millimetre of a straight line: at rest, held at an end stop, or running at
a steady speed) and the pole within 0.6 rad."""


EVERY = 0.02
"""s: the rows :func:`pole_zero` reads, one in this many seconds' worth (a fast log's windows of 1.5 s would otherwise
hold 1,500 rows each, a million-row log 12 GB of them)."""


def pole_zero(log: RigLog, where: str) -> float:
    """The pole's sensor offset in rad: the centre of the hanging pole's swing (its resting angle, or the middle of a
    free swing's extremes) while the cart does not accelerate, minus pi; 0 if it always does.
    A pole resting near theta = 0 (a log that counts 0 hanging) is refused in one line: invpend counts theta in rad, 0
    upright and pi hanging (degrees are refused before: :func:`~invpend.identify.conventions.check_sensors`)."""
    every = max(1, int(round(EVERY / log.period)))
    theta, x = log.theta[::every], log.x[::every]
    k = max(2, int(round(REST / (log.period * every))))
    if len(theta) <= k:
        return 0.0
    windows = np.lib.stride_tricks.sliding_window_view
    angles, places = windows(theta, k), windows(x, k)
    s = np.arange(k) - (k - 1) / 2  # a straight line through each window of x, by least squares
    slope = places @ s / (s @ s)
    off_line = places - places.mean(axis=1, keepdims=True) - slope[:, None] * s
    still = (np.ptp(angles, axis=1) <= 0.6) & (np.max(np.abs(off_line), axis=1) <= 1e-3)
    if not still.any():
        return 0.0
    rest = float(np.median(0.5 * (angles.max(axis=1) + angles.min(axis=1))[still]))
    offset = math.remainder(rest - math.pi, 2 * math.pi)
    if abs(offset) <= 0.5:
        return offset
    if abs(math.remainder(rest, 2 * math.pi)) <= 0.5:
        raise InvalidValue(f"log {where}: the pole rests at theta = {rest:.3g} rad, which this log counts as "
                           f"hanging; invpend counts 0 upright and pi hanging (add pi to theta)")
    raise InvalidValue(f"log {where}: the pole rests at theta = {rest:.3g} rad, neither hanging (pi) nor near it: "
                       f"cannot tell the angle's convention (invpend: rad, 0 upright, pi hanging)")


def zeroed(log: RigLog, where: str) -> tuple[RigLog, float]:
    """(``log`` with the pole's sensor offset taken off theta, the offset in rad: :func:`pole_zero`)."""
    offset = pole_zero(log, where)
    return log._replace(theta=log.theta - offset), offset


def _decimals(period: float) -> int:
    """The decimals a time stamp needs at ``period``: 2 at 20 ms, 3 at 1 ms or 21 ms."""
    return next((d for d in range(2, 8) if abs(round(period, d) - period) < 1e-9), 7)


def write_log(path: str | Path, log: RigLog) -> None:
    """Write ``log`` as :func:`read_log` reads it, atomically."""
    d = _decimals(log.period)
    lines = [",".join(COLUMNS)] + [f"{t:.{d}f},{u:.9g},{x:.9g},{th:.9g}" for t, u, x, th in zip(*log[:4], strict=True)]
    text = "\n".join(lines) + "\n"
    atomic_write(Path(path), lambda f: f.write(text.encode()))


def write_signal(path: str | Path, t: np.ndarray, command: np.ndarray) -> None:
    """An excitation signal to play on a rig: ``t,command``, one row per control period."""
    d = _decimals(float(t[1] - t[0])) if len(t) > 1 else 2
    lines = ["t,command"] + [f"{a:.{d}f},{u:.9g}" for a, u in zip(t, command, strict=True)]
    text = "\n".join(lines) + "\n"
    atomic_write(Path(path), lambda f: f.write(text.encode()))
