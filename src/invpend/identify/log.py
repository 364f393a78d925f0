"""A rig's log: what a real rig gives, one row per control period.

    t,command,x,theta
    0.00,0.0,0.0000,3.1416
    0.02,1.5,0.0000,3.1416

Units s, N, m and rad (theta = 0 upright, pi hanging, as everywhere in invpend). The command in a row acts from
its ``t`` to the next row's; the encoders' readings are taken at ``t``, before it acts. No velocities: a rig
gives none. :func:`read_log` refuses, in one line, a log of another period, with missing rows, or too short.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from invpend.errors import InvalidValue, shown
from invpend.host.files import atomic_write, not_a_regular_file
from invpend.rig.params import CONTROL_PERIOD

COLUMNS = ("t", "command", "x", "theta")
MIN_SECONDS = 5.0
"""The shortest log :func:`read_log` takes: a few swings of the pole (about 1.3 s each) to fit on, and some held out."""


class RigLog(NamedTuple):
    """A log's columns as float64 arrays, one entry per control period."""

    t: np.ndarray
    command: np.ndarray
    x: np.ndarray
    theta: np.ndarray

    @property
    def seconds(self) -> float:
        return len(self.t) * CONTROL_PERIOD

    def part(self, start: int, stop: int) -> RigLog:
        return RigLog(*(column[start:stop] for column in self))


def read_log(path: str | Path, min_seconds: float = MIN_SECONDS) -> RigLog:
    """The log at ``path``, checked: the header, numbers in every cell, one row each control period with none
    missing, and at least ``min_seconds`` of it."""
    why = not_a_regular_file(path)
    if why:
        raise InvalidValue(f"log {path} {why}")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:  # -sig: a byte order mark is skipped
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise InvalidValue(f"log {path} does not exist") from None
    except IsADirectoryError:
        raise InvalidValue(f"log {path} is a folder") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise InvalidValue(f"log {path} is not a CSV text file: {e}") from None
    if not rows or [c.strip() for c in rows[0]] != list(COLUMNS):
        raise InvalidValue(f"log {path} must start with the header {','.join(COLUMNS)}")
    values = []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(COLUMNS):
            raise InvalidValue(f"log {path} line {line}: {len(row)} cells, expected {len(COLUMNS)}")
        try:
            numbers = [float(cell) for cell in row]
        except ValueError:
            raise InvalidValue(f"log {path} line {line}: {shown(row)} holds something that is not a number") from None
        if not all(math.isfinite(v) for v in numbers):
            raise InvalidValue(f"log {path} line {line}: every cell must be finite, got {shown(row)}")
        values.append(numbers)
    data = np.asarray(values, dtype=np.float64).reshape(-1, len(COLUMNS))
    log = RigLog(*data.T)
    check_periods(log, str(path))
    if log.seconds < min_seconds:
        raise InvalidValue(f"log {path} holds {log.seconds:g} s; identification needs at least {min_seconds:g} s")
    return log


def check_periods(log: RigLog, where: str) -> None:
    """One row every control period, none missing, none repeated."""
    if len(log.t) < 2:
        raise InvalidValue(f"log {where} has fewer than two rows")
    gaps = np.diff(log.t)
    back = np.flatnonzero(gaps <= 0)
    if back.size:
        i = int(back[0])
        raise InvalidValue(f"log {where}: rows out of order: t = {log.t[i + 1]:g} s follows t = {log.t[i]:g} s "
                           f"(the rows must be in time order, one per period)")
    bad = np.flatnonzero(np.abs(gaps - CONTROL_PERIOD) > 1e-3 * CONTROL_PERIOD)
    if bad.size:
        i = int(bad[0])
        gap = gaps[i]
        if np.ptp(gaps) < 1e-3 * CONTROL_PERIOD:  # every row the same time apart: another period
            raise InvalidValue(f"log {where}: rows {gap:g} s apart; invpend's control period is {CONTROL_PERIOD:g} s "
                               f"(one row per period)")
        if gap > CONTROL_PERIOD and abs(gap / CONTROL_PERIOD - round(gap / CONTROL_PERIOD)) < 1e-3:
            raise InvalidValue(f"log {where}: {round(gap / CONTROL_PERIOD) - 1:.0f} rows missing after t = "
                               f"{log.t[i]:g} s")
        raise InvalidValue(f"log {where}: rows {gap:g} s apart after t = {log.t[i]:g} s; invpend's control period is "
                           f"{CONTROL_PERIOD:g} s (one row per period)")


def write_log(path: str | Path, log: RigLog) -> None:
    """Write ``log`` as :func:`read_log` reads it, atomically."""
    lines = [",".join(COLUMNS)] + [f"{t:.2f},{u:.9g},{x:.9g},{th:.9g}" for t, u, x, th in zip(*log, strict=True)]
    text = "\n".join(lines) + "\n"
    atomic_write(Path(path), lambda f: f.write(text.encode()))


def write_signal(path: str | Path, t: np.ndarray, command: np.ndarray) -> None:
    """An excitation signal to play on a rig: ``t,command``, one row per control period."""
    lines = ["t,command"] + [f"{a:.2f},{u:.9g}" for a, u in zip(t, command, strict=True)]
    text = "\n".join(lines) + "\n"
    atomic_write(Path(path), lambda f: f.write(text.encode()))
