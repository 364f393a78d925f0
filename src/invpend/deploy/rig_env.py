"""A real rig as a Gymnasium environment, ``invpend/CartPoleRig-v0``: the observation, action and reward of
``invpend/CartPoleSwingUp-v0``, stepped in real time at the rig's period through the link and the supervisor.

Where it differs from a simulated environment, because time is real:

- ``step`` returns at the next period's deadline (monotonic, absolute: no drift), with the reading taken then; an
  agent that takes longer than a period to choose its action makes the step late, and ``info["late"]`` counts the
  periods it missed. The action answers the last observation at once (it is sent when ``step`` is called).
- ``reset`` takes seconds: the rig brings the cart to the centre (a gentle PD on its position, the pole hanging) and
  waits, disabled, for the pole to hang still; a time-out fails in one line. ``seed`` does not make a rig repeat.
- An episode ends (terminated) where the cart leaves the rail or the supervisor stops the rig (an end switch, a fault,
  two readings in a row lost: ``info["stopped"]`` says why); the rig is then disabled until the next ``reset``.
- ``close`` disables the rig and closes the link; so does the interpreter's exit, and an error in ``step``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from invpend.deploy.link import Link, open_link
from invpend.deploy.loop import _disable, _sleep_until, connect, settle
from invpend.deploy.protocol import Command, Reading, Sample
from invpend.deploy.supervisor import WATCHDOG_PERIODS, Supervisor
from invpend.envs.task import TaskConfig, observation, outcome
from invpend.errors import InvalidValue
from invpend.rig.rigfile import load_rig

__all__ = ["HOMING_TIMEOUT", "RIG_ENV_ID", "CartPoleRigEnv"]

RIG_ENV_ID = "invpend/CartPoleRig-v0"
HOMING_TIMEOUT = 20.0
"""Seconds ``reset`` gives the cart to reach the centre, and then the pole to hang still."""
HOME = 0.01
"""The cart is home within this many m of the centre, slower than this many m/s."""
HOMING_SPEED = 0.1
"""The homing's cruising speed in m/s: slow, so that the pole hardly swings."""
HOMING_TIME = 0.3
"""The homing cart's speed is its distance from the centre over this many s (near the centre)."""
HOMING_GRIP = 0.5
"""The time constant in s with which the homing cart's speed follows the speed wanted: slower than the pole's swing,
which the damping's motion of the cart must reach."""
DAMPING = 0.3
"""m/rad: the homing cart's acceleration per rad/s of the pole's swing (its cosine's share), which damps it."""
STILL_SWING = 0.004
"""rad: the pole's swing (its angle from hanging and its rate over its natural frequency) at which homing ends."""


class CartPoleRigEnv(gym.Env):
    """Swing-up and balance on a real rig (or ``invpend emulate``'s) over ``link``, described by ``rig_file``.

    :param rig_file: the rig file (its period, encoders, command unit, limits: the rig's hello must agree)
    :param link: ``udp:HOST:PORT`` or ``serial:PORT@BAUD``
    :param task: the reward's weights and the episode's duration (:class:`~invpend.envs.task.TaskConfig`)
    :param guard: the supervisor's software limit at the rail
    """

    metadata = {"render_modes": []}

    def __init__(self, rig_file: str, link: str, task: TaskConfig | None = None, guard: bool = True,
                 homing_timeout: float = HOMING_TIMEOUT):
        rig = load_rig(rig_file)
        self.params, self.scale = rig.plant, rig.command
        self.task = task if task is not None else TaskConfig()
        if not isinstance(self.task, TaskConfig):
            raise InvalidValue(f"task must be a TaskConfig, got {type(self.task).__name__}")
        self.supervisor = Supervisor(self.params, self.scale, guard)
        self.dt = self.params.control_period
        self.max_episode_steps = self.task.steps(self.dt)
        self.homing_timeout = float(homing_timeout)
        big = np.finfo(np.float32).max
        high = np.array([1.0, 1.0, big, big, big], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._link: Link = open_link(link)
        self.closed = False
        self._where = link
        try:
            self.hello, self.notes = connect(self._link, rig, link)
        except BaseException:
            self._link.close()
            raise
        self._seq, self._enabled, self._offset = 0, False, 0.0
        self._stopped: str | None = "not reset"
        self._state = np.array([0.0, 0.0, math.pi, 0.0])

    # -- the link, a period at a time ------------------------------------------------------------------------------

    def _read(self, deadline: float) -> Reading | None:
        """Wait for the deadline, sample, and wait (up to the silence the supervisor allows) for the reading."""
        _sleep_until(deadline)
        self._seq = (self._seq + 1) & 0xFFFF
        self._link.send(Sample(self._seq))
        end = time.monotonic() + WATCHDOG_PERIODS * self.dt
        while (left := end - time.monotonic()) > 0:
            frame = self._link.receive(left)
            if isinstance(frame, Reading) and frame.seq == self._seq:
                return frame
        return None

    def _observe(self, reading: Reading, periods: int) -> str | None:
        x, theta = self.hello.position(reading)
        angle = theta - self._offset
        rates = (np.array([x, angle]) - self._state[[0, 2]]) / (periods * self.dt)
        self._state = np.array([x, rates[0], angle, rates[1]])
        return self.supervisor.verdict(reading, x, theta)

    def _send(self, value: float, enable: bool) -> None:
        self._link.send(Command(self._seq, value, enable))
        self._enabled = enable

    # -- Gymnasium ------------------------------------------------------------------------------------------------

    def _home(self) -> None:
        """The cart to the centre and the pole's swing damped, then the rig disabled. The cart's speed follows
        ``-x / HOMING_TIME`` (at most :data:`HOMING_SPEED`) under a proportional force on the speed's error, with
        the rig file's dry friction and dead zone fed forward so that the cart does not stall short of the centre;
        beside it the cart accelerates by ``DAMPING theta_dot cos(theta)``, which takes the swing's energy away
        (Astrom and Furuta's ``dE/dt = -m l cos(theta) theta_dot x_ddot``, as the energy swing-up pumps it in), so
        that a pole without friction at its hinge comes to rest too."""
        p = self.params
        mass, stiction = p.cart_mass + p.pole_mass, p.coulomb_friction + p.force_deadband
        omega = math.sqrt(p.pole_mass * p.gravity * p.pole_half_length
                          / (p.pole_centroid_inertia + p.pole_mass * p.pole_half_length ** 2))
        end = time.monotonic() + self.homing_timeout
        deadline, first = time.monotonic(), True
        while time.monotonic() < end:
            reading = self._read(deadline)
            deadline += self.dt
            if reading is None:
                continue
            if first:  # the first reading's velocity is zero: the estimate starts from it
                x, theta = self.hello.position(reading)
                self._state, first = np.array([x, 0.0, theta - self._offset, 0.0]), False
            stop = self._observe(reading, 1)
            x, v, theta, rate = self._state
            swing = math.hypot(math.remainder(theta - math.pi, 2 * math.pi), rate / omega)
            if abs(x) < HOME and abs(v) < HOME and swing < STILL_SWING:
                self._send(0.0, False)
                return
            if stop is not None and "end switch" not in stop:
                self._send(0.0, False)
                raise InvalidValue(f"homing stopped: {stop}")
            wanted = float(np.clip(-x / HOMING_TIME, -HOMING_SPEED, HOMING_SPEED))
            force = mass * ((wanted - v) / HOMING_GRIP + DAMPING * rate * math.cos(theta)) \
                + math.copysign(stiction, wanted)
            force = float(np.clip(force, -0.3 * p.max_force, 0.3 * p.max_force))
            self._send(self.scale.to_unit(force), True)
        self._send(0.0, False)
        raise InvalidValue(f"homing did not bring the cart within {HOME * 100:g} cm of the centre in "
                           f"{self.homing_timeout:g} s")

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._stopped = "not reset: the last reset failed"  # until this one succeeds
        try:
            self._home()
            self._offset = settle(self._link, self.hello, self.homing_timeout)
            self._deadline = time.monotonic() + self.dt
            reading = self._read(self._deadline)
            if reading is None:
                raise InvalidValue(f"no reading from the rig at {self._where} after homing")
            x, theta = self.hello.position(reading)
            self._state = np.array([x, 0.0, theta - self._offset, 0.0])
        except BaseException:
            _disable(self._link, self._seq)
            raise
        self._steps, self._stopped = 0, None
        return observation(self._state), {"state": self._state.copy(), "theta_offset": self._offset}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._stopped is not None:
            raise InvalidValue(f"the rig is stopped ({self._stopped}): reset it first")
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        if not math.isfinite(a):
            raise InvalidValue(f"the action must be finite, got {a}")
        try:
            value, limited = self.supervisor.command(a * self.params.max_force, self._state)
            self._send(value, True)
            now = time.monotonic()
            late = max(0, int((now - self._deadline) / self.dt))
            self._deadline += (late + 1) * self.dt
            reading = self._read(self._deadline)
            if reading is None:
                reading = self._read(self._deadline + self.dt)  # one lost is ridden through, two are not
                late += 1
                self._deadline += self.dt
            stop = (f"no reading from the rig for {WATCHDOG_PERIODS:g} periods" if reading is None
                    else self._observe(reading, late + 1))
        except BaseException:
            _disable(self._link, self._seq)
            raise
        applied = self.scale.to_newtons(value)
        reward, off = outcome(self._state, applied, self.task, self.params.track_limit)
        self._steps += 1
        terminated = bool(off) or stop is not None
        if stop is not None:
            self._stopped = stop
            _disable(self._link, self._seq)
        truncated = not terminated and self._steps >= self.max_episode_steps
        info = {"state": self._state.copy(), "force": applied, "guarded": limited, "late": late, "stopped": stop}
        return observation(self._state), float(reward), terminated, truncated, info

    def close(self) -> None:
        if not getattr(self, "closed", True):
            self.closed = True
            _disable(self._link, self._seq)
            self._link.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001  # the interpreter is going: nothing to tell
            pass

