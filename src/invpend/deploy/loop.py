"""The real-time loop on the PC: read, supervise, act, log, wait for the deadline.

Each period k has a deadline ``t0 + k Ts`` on the monotonic clock (absolute, so that lateness never accumulates into
drift). At it the loop asks the rig for a reading (:class:`~invpend.deploy.protocol.Sample`); when the reading
comes, the controller's force goes through the :class:`~invpend.deploy.supervisor.Supervisor` and out as the rig's
command, and the row is logged. Measured every period: the start error (how late the loop woke after its deadline)
and the round trip (the sample's request to its reading). A reading overtaken by a newer one is a row marked lost,
whose command is the one the rig held; a link silent for
:data:`~invpend.deploy.supervisor.WATCHDOG_PERIODS` ends the run.

Every way out (the duration's end, a supervisor's stop, an error, Ctrl-C) sends the rig a disabling command first and
leaves the log whole: rows are written line by line as they come, so a killed run's log reads up to its last row.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from invpend.deploy.link import Link
from invpend.deploy.protocol import PROTOCOL_VERSION, Command, Hello, HelloRequest, Reading, Sample
from invpend.deploy.supervisor import WATCHDOG_PERIODS, Supervisor
from invpend.errors import InvalidValue
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import CommandScale, RigFile

__all__ = ["LOG_COLUMNS", "REALTIME_PRIORITY", "RunResult", "check_hello", "connect", "drive", "real_time", "realtime",
           "settle"]

LOG_COLUMNS = ("t", "command", "x", "theta", "lost", "start_error_s", "round_trip_s", "supervisor")
"""A run's log: ``invpend identify``'s four columns (s, the rig's unit, m, rad with the rig's zero and sign), then the
loop's own, which identify ignores (``lost``: 1 for a row whose reading the link lost, its command the one held)."""
CONNECT_SECONDS = 2.0
"""How long the loop waits for the rig's hello."""
STILL_SECONDS, STILL_RANGE = 0.5, 0.01
"""The pole hangs still when its angle stays within this many rad over this many seconds (:func:`settle`)."""
SETTLE_TIMEOUT = 15.0
"""How long :func:`settle` waits for the pole to come to rest hanging."""
DISABLES = 3
"""Disabling commands sent on every way out, so that one lost frame does not leave the rig enabled."""


def check_hello(hello: Hello, plant: PlantParams, scale: CommandScale, where: str) -> list[str]:
    """Refuse, in one line, a rig whose hello disagrees with the rig file (its protocol, period, encoders or command
    unit); the notes of what the rig file left open (its encoders, where it counts none)."""
    if hello.version != PROTOCOL_VERSION:
        raise InvalidValue(f"the rig at {where} speaks protocol {hello.version}; invpend speaks {PROTOCOL_VERSION}")
    if not math.isclose(hello.period, plant.control_period, rel_tol=1e-4, abs_tol=1e-6):
        raise InvalidValue(f"the rig at {where} runs at a period of {hello.period * 1000:g} ms, the rig file at "
                           f"{plant.control_period * 1000:g} ms (control_period)")
    if hello.mode != 0:
        raise InvalidValue(f"the rig at {where} runs its own controller (on-board mode); invpend run drives a rig in "
                           f"PC mode (build its firmware with INVPEND_MODE_PC)")
    if hello.command_unit != scale.unit:
        raise InvalidValue(f"the rig at {where} is commanded in {hello.command_unit}, the rig file in {scale.unit} "
                           f"([command] unit)")
    if not math.isclose(hello.command_limit, scale.limit(plant), rel_tol=1e-3):
        raise InvalidValue(f"the rig at {where} takes commands up to {hello.command_limit:g} {scale.unit}, the rig "
                           f"file up to {scale.limit(plant):g} {scale.unit} (force_limit over [command] gain)")
    if hello.x_counts_per_m == 0 or hello.theta_counts_per_rev == 0:
        raise InvalidValue(f"the rig at {where} states an encoder of 0 counts")
    notes = []
    for name, counts, given in (("x_resolution", abs(hello.x_counts_per_m), plant.x_resolution),
                                ("theta_counts", abs(hello.theta_counts_per_rev), plant.theta_counts)):
        rig_value = 1.0 / counts if name == "x_resolution" else counts
        if given in (0.0, math.inf):
            notes.append(f"the rig file gives no {name}; the rig's is {rig_value:g}")
        elif not math.isclose(rig_value, given, rel_tol=1e-4):
            raise InvalidValue(f"the rig at {where} has {name} {rig_value:g}, the rig file {given:g}")
    return notes


def connect(link: Link, rig: RigFile, where: str, timeout: float = CONNECT_SECONDS) -> tuple[Hello, list[str]]:
    """The rig's hello, asked for until it comes (a frame may be lost), checked against ``rig``
    (:func:`check_hello`)."""
    end = time.monotonic() + timeout
    seq = 0
    while time.monotonic() < end:
        link.send(HelloRequest(seq))
        seq += 1
        reply_by = time.monotonic() + 0.1
        while time.monotonic() < reply_by:
            frame = link.receive(reply_by - time.monotonic())
            if isinstance(frame, Hello):
                return frame, check_hello(frame, rig.plant, rig.command, where)
    raise InvalidValue(f"no rig answers at {where} within {timeout:g} s (is it on, and the link right?)")


def _disable(link: Link, seq: int) -> None:
    for _ in range(DISABLES):
        try:
            link.send(Command(seq & 0xFFFF, 0.0, False))
        except OSError:
            return


def _poll(link: Link, seq: int, timeout: float) -> Reading | None:
    """One reading asked for and waited on (outside the loop: connecting and settling)."""
    link.send(Sample(seq & 0xFFFF))
    end = time.monotonic() + timeout
    while (left := end - time.monotonic()) > 0:
        frame = link.receive(left)
        if isinstance(frame, Reading) and frame.seq == seq & 0xFFFF:
            return frame
    return None


def settle(link: Link, hello: Hello, timeout: float = SETTLE_TIMEOUT) -> float:
    """Wait, the rig disabled, for the pole to hang still; the angle it hangs at, less pi: the offset of the rig's
    zero, which the controller's angle is taken from (0 upright). One line if it does not come to rest in
    ``timeout``, or rests away from hanging."""
    period = hello.period
    window = max(2, int(round(STILL_SECONDS / period)))
    angles: list[float] = []
    end = time.monotonic() + timeout
    seq = 0
    while time.monotonic() < end:
        tick = time.monotonic()
        link.send(Command(seq & 0xFFFF, 0.0, False))
        reading = _poll(link, seq, 2 * period)
        seq += 1
        if reading is not None:
            angles.append(hello.position(reading)[1])
            recent = angles[-window:]
            if len(recent) == window and max(recent) - min(recent) <= STILL_RANGE:
                offset = math.remainder(float(np.mean(recent)) - math.pi, 2 * math.pi)
                if abs(offset) > 0.5:
                    raise InvalidValue(f"the pole rests at {np.mean(recent):.3g} rad, not hanging (pi): is the rig's "
                                       f"zero (its hello's theta at count 0) or the pole's sign right?")
                return offset
        time.sleep(max(0.0, tick + period - time.monotonic()))
    raise InvalidValue(f"the pole did not come to rest hanging within {timeout:g} s (within {STILL_RANGE} rad over "
                       f"{STILL_SECONDS} s)")


@dataclass
class RunResult:
    """What a run did: why it ended (None: its duration ran out), and its measurements."""

    reason: str | None
    exit_code: int
    rows: int
    lost: int
    start_error: np.ndarray
    round_trip: np.ndarray
    guarded: int
    theta_offset: float
    log: Path
    trajectory: Any = None
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        """The end of run's summary: balanced, the swing-up time, the largest |x|, the timing, frames lost."""
        from invpend.evaluation.metrics import metrics

        m = metrics(self.trajectory) if self.trajectory is not None and len(self.trajectory.t) > 1 else None

        def stats(values: np.ndarray) -> dict:
            v = values[np.isfinite(values)] * 1000
            return ({"p50_ms": float(np.percentile(v, 50)), "p99_ms": float(np.percentile(v, 99)),
                     "max_ms": float(v.max())} if v.size else {"p50_ms": None, "p99_ms": None, "max_ms": None})

        return {"ended": self.reason or "duration", "rows": int(self.rows), "lost": int(self.lost),
                "guarded": int(self.guarded),
                "balanced": bool(m.balanced) if m else False,
                "swing_up_time_s": m.swing_up_time if m and math.isfinite(m.swing_up_time) else None,
                "max_abs_x_m": m.run_max_abs_x if m else None, "theta_offset_rad": self.theta_offset,
                "start_error": stats(self.start_error), "round_trip": stats(self.round_trip), "log": str(self.log),
                "notes": self.notes}


class _Log:
    """The run's log, a row a line, each written out as it comes (line-buffered: a killed run leaves whole rows)."""

    def __init__(self, path: Path, period: float):
        self._file: TextIO = open(path, "w", buffering=1, encoding="utf-8")  # noqa: SIM115  # closed by close()
        self._file.write(",".join(LOG_COLUMNS) + "\n")
        self._decimals = next((d for d in range(2, 8) if abs(round(period, d) - period) < 1e-9), 7)

    def row(self, t: float, command: float, x: float, theta: float, lost: bool, start_error: float,
            round_trip: float, state: str) -> None:
        position = "nan,nan" if lost else f"{x:.9g},{theta:.9g}"
        self._file.write(f"{t:.{self._decimals}f},{command:.9g},{position},{int(lost)},{start_error:.6f},"
                         f"{round_trip:.6f},{state}\n")

    def close(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()


SPIN = 3e-4
"""The last seconds before a deadline are spun, not slept: a sleep's (or a select's) wake-up is later than that by
up to a few tenths of a millisecond."""


REALTIME_PRIORITY = 50
"""The SCHED_FIFO priority a real-time loop asks for (1-99; the kernel's own threads run at 50 and up)."""


def realtime(priority: int = REALTIME_PRIORITY) -> str | None:
    """Ask Linux to run the calling thread first-in first-out at ``priority``, as a real-time loop needs (on a shared
    virtual machine the deadline loop's p99 lateness fell from about 0.1 ms to 3 us with it); a note of why not, where
    it is refused (another system, or no right to it: root or CAP_SYS_NICE), else None. Only for a loop that sleeps
    most of each period: the kernel throttles a real-time thread that keeps a core busy (for 50 ms of each second by
    default), which a loop would feel as its rig falling silent. :func:`real_time` gives the scheduling back."""
    if not hasattr(os, "sched_setscheduler"):
        return "real-time scheduling is not available here: timing as the scheduler gives it"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as e:
        return f"real-time priority refused ({e.strerror or e}; run as root or with CAP_SYS_NICE): timing as the " \
               f"scheduler gives it"
    return None


@contextlib.contextmanager
def real_time(asked: bool = True) -> Iterator[str | None]:
    """The calling thread at real-time priority (:func:`realtime`) inside the block where ``asked``, its scheduling
    before given back on leaving it; yields the note of a refusal, or None."""
    if not asked or not hasattr(os, "sched_getscheduler"):
        yield None
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    refused = realtime()
    try:
        yield refused
    finally:
        if refused is None:
            os.sched_setscheduler(0, policy, param)


def _sleep_until(deadline: float) -> None:
    left = deadline - time.monotonic()
    if left > SPIN:
        time.sleep(left - SPIN)
    while time.monotonic() < deadline:
        pass


Force = Callable[[int, float, np.ndarray], float]
"""What drives the rig: ``(k, t, state) -> force in N`` at period k, with the state (x, x_dot, theta, theta_dot) the
loop estimates."""


class _Loop:
    """One run's state between periods: what was asked, what came, what is held."""

    def __init__(self, link: Link, hello: Hello, supervisor: Supervisor, force: Force, n: int, log: _Log,
                 theta_offset: float):
        self.link, self.hello, self.supervisor, self.force, self.log = link, hello, supervisor, force, log
        self.period, self.offset = hello.period, theta_offset
        self.start_error, self.round_trip = np.full(n, np.nan), np.full(n, np.nan)
        self.states, self.commands, self.sent_at = np.full((n, 4), np.nan), np.zeros(n), np.zeros(n)
        self.next_row, self.lost, self.guarded, self.held = 0, 0, 0, 0.0
        self.previous: tuple[int, float, float] | None = None

    def ask(self, k: int, deadline: float) -> None:
        """Period k's start: wait for its deadline, ask for its reading."""
        _sleep_until(deadline)
        now = time.monotonic()
        self.start_error[k], self.sent_at[k] = now - deadline, now
        self.link.send(Sample(k & 0xFFFF))

    def estimate(self, j: int, x: float, angle: float) -> np.ndarray:
        """The state the controller works with: the positions and their backward differences (over the periods
        since the last reading that came: a lost one lengthens the difference, it does not zero it)."""
        rate = np.zeros(2) if self.previous is None else (
            (np.array([x, angle]) - self.previous[1:]) / ((j - self.previous[0]) * self.period))
        self.previous = (j, x, angle)
        return np.array([x, rate[0], angle, rate[1]])

    def answer(self, frame: Reading, j: int, now: float) -> str | None:
        """Period j's reading came: the rows it overtook marked lost, the command sent, the row logged; the
        supervisor's reason to stop, if any."""
        for skipped in range(self.next_row, j):
            self.lost += 1
            self.commands[skipped] = self.held
            self.log.row(skipped * self.period, self.held, math.nan, math.nan, True, self.start_error[skipped],
                         math.nan, "lost")
        x, theta = self.hello.position(frame)
        self.round_trip[j] = now - self.sent_at[j]
        stop = self.supervisor.verdict(frame, x, theta)
        state = self.estimate(j, x, theta - self.offset)
        value, limited = (0.0, False) if stop else self.supervisor.command(self.force(j, j * self.period, state),
                                                                           state)
        self.link.send(Command(j & 0xFFFF, value, stop is None))
        self.held, self.guarded = value, self.guarded + limited
        self.states[j], self.commands[j] = state, value
        self.log.row(j * self.period, value, x, theta, False, self.start_error[j], self.round_trip[j],
                     "stop" if stop else ("guard" if limited else "ok"))
        self.next_row = j + 1
        return stop


def drive(link: Link, hello: Hello, supervisor: Supervisor, force: Force, duration: float, log_path: str | Path,
          theta_offset: float = 0.0, progress: Callable[[dict], None] | None = None) -> RunResult:
    """Run the closed loop for ``duration`` s: a row logged each period, the rig disabled on every way out."""
    period = hello.period
    n = int(round(duration / period))
    loop = _Loop(link, hello, supervisor, force, n, _Log(Path(log_path), period), theta_offset)
    reason, code = None, 0
    silent = WATCHDOG_PERIODS * period
    t0 = time.monotonic() + period
    last_heard, shown, k = t0, 0.0, 0
    try:
        while loop.next_row < n:
            if k < n:
                loop.ask(k, t0 + k * period)
                k += 1
            wake = t0 + k * period - SPIN if k < n else time.monotonic() + silent
            while (left := wake - time.monotonic()) > 0 and loop.next_row < n:
                frame = link.receive(left)
                now = time.monotonic()
                j = k - 1 - ((k - 1 - frame.seq) & 0xFFFF) if isinstance(frame, Reading) else -1  # seq unwrapped
                if loop.next_row <= j < k:  # else none, a late duplicate or a stranger's
                    last_heard = now
                    reason = loop.answer(frame, j, now)  # type: ignore[arg-type]  # a Reading when j >= 0
                    if reason is not None:
                        raise _Stop
                    if progress is not None and j * period - shown >= 1.0:
                        shown = j * period
                        progress({"t": shown, "duration": duration, "x": loop.states[j, 0],
                                  "theta": math.remainder(loop.states[j, 2], 2 * math.pi), "lost": loop.lost})
                elif now - last_heard > silent:
                    reason = f"no reading from the rig for {WATCHDOG_PERIODS:g} periods (the link or the rig is down)"
                    raise _Stop
    except _Stop:
        code = 2
    except KeyboardInterrupt:
        reason, code = "interrupted (Ctrl-C)", 130
    finally:
        _disable(link, loop.next_row)
        if reason is not None and loop.next_row < n:
            loop.log.row(loop.next_row * period, 0.0, math.nan, math.nan, True, math.nan, math.nan, "stop")
        loop.log.close()
    rows = loop.next_row
    return RunResult(reason, code, rows, loop.lost, loop.start_error[:rows], loop.round_trip[:rows], loop.guarded,
                     theta_offset, Path(log_path), _trajectory(loop.states[:rows], loop.commands[:rows], period,
                                                               supervisor.plant))


class _Stop(Exception):
    """The supervisor ends the run (its reason kept by the loop)."""


def _trajectory(states: np.ndarray, commands: np.ndarray, period: float, plant: PlantParams):
    from invpend.evaluation.simulate import Trajectory

    seen = np.isfinite(states[:, 0])
    if seen.sum() < 2:
        return None
    t = np.arange(len(states)) * period
    filled = np.column_stack([np.interp(t, t[seen], states[seen, i]) for i in range(4)])
    return Trajectory(t, filled, commands, np.zeros(len(t)), track_limit=plant.track_limit)
