"""A rig behind the link: invpend's rig (or MuJoCo) in real time, speaking the protocol's rig side, with the link's
latency, jitter and lost frames as parameters, end stops and end switches, and a watchdog. ``invpend run`` is tested
against it, and a lab rehearses on it before the hardware.

The plant runs on the wall clock: it is stepped in steps of at most :data:`PHYSICS_STEP` (a whole fraction of the
rig's period), each under the command held at its start, up to the moment a frame arrives; a reading is the plant
at the moment the rig latches it, read as the rig's encoders count. Every effect of the rig file's plant acts (the
actuator's lag and dead zone, the frictions, a DC motor, the encoders' counts), through the same rig step
(:func:`invpend.rig.step.drive`) as every simulation.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np

from invpend.deploy.link import PtyLink, UdpRigSide
from invpend.deploy.protocol import (
    FLAGS,
    PROTOCOL_VERSION,
    Command,
    Frame,
    Heartbeat,
    Hello,
    HelloRequest,
    Reading,
    Sample,
)
from invpend.deploy.supervisor import WATCHDOG_PERIODS
from invpend.errors import InvalidValue
from invpend.rig import scalar
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import CommandScale

__all__ = ["PHYSICS_STEP", "Emulator", "LinkEffects", "RealTimePlant", "hello_of"]

PHYSICS_STEP = 1e-3
"""The emulated plant's longest step in s: a command that arrives mid-period acts within a millisecond of it."""
FINE_COUNTS = 2**20
"""Counts per revolution of an emulated pole whose rig file counts none (exact): 6 urad a count."""
FINE_X = 1e6
"""Counts per metre of an emulated cart whose rig file counts none: a micrometre a count."""
END_SWITCH = 1e-3
"""How near the end stop (m) an end switch trips."""


def hello_of(plant: PlantParams, scale: CommandScale) -> Hello:
    """The hello a rig of ``plant`` commanded in ``scale`` sends (encoders zeroed with the pole hanging)."""
    return Hello(0, PROTOCOL_VERSION, plant.control_period,
                 1.0 / plant.x_resolution if plant.x_resolution > 0 else FINE_X,
                 plant.theta_counts if math.isfinite(plant.theta_counts) else FINE_COUNTS,
                 math.pi, scale.unit, scale.limit(plant))


@dataclass(frozen=True)
class LinkEffects:
    """What the link does to the rig's frames."""

    latency: float = 0.0
    """Seconds each frame the rig sends takes to leave it (the link's and the rig's delay in one)."""
    jitter: float = 0.0
    """A further delay drawn uniformly from 0 to this many seconds, frame by frame."""
    drop: float = 0.0
    """The share of frames lost, each way."""
    seed: int = 0
    """Which frames are lost (decided by each frame's kind and number: the same frames go whatever the timing)."""

    def __post_init__(self) -> None:
        for name in ("latency", "jitter"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= 1.0):
                raise InvalidValue(f"--{name} must be from 0 to 1 s, got {value:g}")
        if not (math.isfinite(self.drop) and 0 <= self.drop < 1):
            raise InvalidValue(f"--drop must be a share from 0 to below 1, got {self.drop:g}")

    def lost(self, kind: int, seq: int, direction: int) -> bool:
        if self.drop <= 0:
            return False
        z = (self.seed * 0x9E3779B97F4A7C15 + kind * 0xBF58476D1CE4E5B9 + seq * 0x94D049BB133111EB + direction) \
            & 0xFFFFFFFFFFFFFFFF
        for shift, mult in ((30, 0xBF58476D1CE4E5B9), (27, 0x94D049BB133111EB)):  # splitmix64's finaliser
            z = ((z ^ (z >> shift)) * mult) & 0xFFFFFFFFFFFFFFFF
        return ((z ^ (z >> 31)) >> 11) / 2**53 < self.drop


class RealTimePlant:
    """The rig file's plant on the wall clock: stepped in steps of at most :data:`PHYSICS_STEP` (a whole fraction of
    its period), each under the command held at its start, up to the moment it is asked about; its end stops, and its
    encoders' counts as its hello states them (:func:`hello_of`)."""

    def __init__(self, plant: PlantParams, scale: CommandScale, engine: str = "invpend",
                 start: tuple = (0.0, 0.0, math.pi, 0.0)):
        self.plant, self.scale, self.engine = plant, scale, engine
        period = plant.control_period
        steps = max(1, math.ceil(period / PHYSICS_STEP - 1e-9))
        self.h = period / steps
        fine = plant.replace(control_period=self.h, substeps=max(1, math.ceil(plant.substeps / steps)))
        self.hello = hello_of(plant, scale)
        if engine == "mujoco":
            from invpend.evaluation.mujoco_engine import MujocoCartPole

            self._mujoco = MujocoCartPole(fine, end_stops=plant.track_limit)
            self._mujoco.reset(start)
        elif engine == "invpend":
            self._params, self._wiring = scalar.float_rig(fine)
            self._state = rig.at_rest(np.asarray(start, float), self._params, self._wiring, scalar.FLOAT)
            # one step thrown away: the compiled step loads now (0.2-0.7 s), not while the first reading is awaited
            rig.drive(self._state, 0.0, self._params, self._wiring, 0.0, scalar.FLOAT)
        else:
            raise InvalidValue(f"--engine must be invpend or mujoco, got {engine!r}")
        self.command, self.enabled = 0.0, False
        self.t0 = time.monotonic()
        self._steps = 0

    @property
    def state(self) -> np.ndarray:
        """The plant's true state now (x, x_dot, theta, theta_dot)."""
        return self._mujoco.state() if self.engine == "mujoco" else np.asarray(self._state.plant)

    def _step(self) -> None:
        force = self.scale.to_newtons(self.command) if self.enabled else 0.0
        if self.engine == "mujoco":
            self._mujoco.step(force)
            return
        s = rig.drive(self._state, force, self._params, self._wiring, 0.0, scalar.FLOAT)
        plant = np.asarray(s.plant, float)
        limit = self.plant.track_limit
        if abs(plant[0]) > limit:  # the end stop: the cart stops dead against it
            plant = plant.copy()
            plant[0], plant[1] = math.copysign(limit, plant[0]), 0.0
            s = s._replace(plant=plant)
        self._state = s

    def advance(self, now: float) -> None:
        """Step the plant up to ``now`` (monotonic seconds)."""
        due = int((now - self.t0) / self.h)
        while self._steps < due:
            self._step()
            self._steps += 1

    def drive(self, command: float, enabled: bool, now: float) -> None:
        """From ``now`` on, ``command`` (the rig's unit, clipped to its limit; a NaN is 0), the motor enabled or not."""
        self.advance(now)
        limit = self.hello.command_limit
        value = command if math.isfinite(command) else 0.0
        self.command, self.enabled = min(max(value, -limit), limit), bool(enabled)

    def counts(self, now: float) -> tuple[int, int, int]:
        """(the cart's count, the pole's count, the end switches' flags) at ``now``."""
        self.advance(now)
        x, _, theta, _ = self.state
        flags = 0
        if x <= -self.plant.track_limit + END_SWITCH:
            flags |= FLAGS["end_low"]
        if x >= self.plant.track_limit - END_SWITCH:
            flags |= FLAGS["end_high"]
        per_rad = self.hello.theta_counts_per_rev / (2 * math.pi)
        return (int(round(x * self.hello.x_counts_per_m)), int(round((theta - self.hello.theta_at_zero) * per_rad)),
                flags)


@dataclass
class Emulator:
    """One emulated rig on ``side`` (:func:`invpend.deploy.link.open_rig_side`); :meth:`serve` runs it."""

    plant: PlantParams
    scale: CommandScale
    side: UdpRigSide | PtyLink
    effects: LinkEffects = field(default_factory=LinkEffects)
    engine: str = "invpend"
    start: tuple = (0.0, 0.0, math.pi, 0.0)

    def __post_init__(self) -> None:
        self.rig = RealTimePlant(self.plant, self.scale, self.engine, self.start)
        self.hello = self.rig.hello
        self._rng = np.random.default_rng(self.effects.seed)
        self.flags = 0
        self._out: list[tuple[float, int, Frame]] = []
        self._sent = 0
        self.served = {"readings": 0, "commands": 0, "lost_in": 0, "lost_out": 0, "watchdog": 0}

    @property
    def state(self) -> np.ndarray:
        return self.rig.state

    def _reading(self, seq: int, now: float) -> Reading:
        x, theta, ends = self.rig.counts(now)
        flags = self.flags | ends | (FLAGS["enabled"] if self.rig.enabled else 0)
        return Reading(seq, int((now - self.rig.t0) * 1e6) & 0xFFFFFFFF, x, theta, flags)

    def _send(self, frame: Frame, now: float) -> None:
        if self.effects.lost(frame.kind, frame.seq, 1):
            self.served["lost_out"] += 1
            return
        delay = self.effects.latency + (self._rng.uniform(0, self.effects.jitter) if self.effects.jitter else 0.0)
        self._sent += 1
        heapq.heappush(self._out, (now + delay, self._sent, frame))

    def _handle(self, frame: Frame, now: float) -> None:
        if self.effects.lost(frame.kind, frame.seq, 0):
            self.served["lost_in"] += 1
            return
        if isinstance(frame, HelloRequest):
            self.flags = 0
            self.rig.drive(0.0, False, now)  # a new session starts disabled
            self._send(self.hello, now)
        elif isinstance(frame, Sample):
            self.served["readings"] += 1
            self._send(self._reading(frame.seq, now), now)
        elif isinstance(frame, Command):
            self.served["commands"] += 1
            self._last_command = now
            if frame.enable and not self.rig.enabled:
                self.flags &= ~FLAGS["watchdog"]
            self.rig.drive(frame.value, bool(frame.enable) and not self.flags & FLAGS["watchdog"], now)
        elif isinstance(frame, Heartbeat):
            self._send(Heartbeat(frame.seq), now)

    def serve(self, duration: float = math.inf, stop=None) -> dict:
        """Play the rig for ``duration`` s of wall clock (or until ``stop()`` is true); what it served."""
        self.rig.t0 = time.monotonic()
        self._last_command = self.rig.t0
        watchdog = WATCHDOG_PERIODS * self.plant.control_period
        end = self.rig.t0 + duration
        h = self.rig.h
        while True:
            now = time.monotonic()
            if now >= end or (stop is not None and stop()):
                break
            wait = min(h, end - now, (self._out[0][0] - now) if self._out else h)
            frame = self.side.receive(max(wait, 0.0))
            now = time.monotonic()
            self.rig.advance(now)
            if frame is not None:
                self._handle(frame, now)
            while self._out and self._out[0][0] <= now:
                self.side.send(heapq.heappop(self._out)[2])
            if self.rig.enabled and now - self._last_command > watchdog:
                self.rig.drive(0.0, False, now)
                self.flags |= FLAGS["watchdog"]
                self.served["watchdog"] += 1
        return self.served
