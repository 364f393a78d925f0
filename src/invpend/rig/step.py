"""The rig: the closed loop between a controller's command and what it reads back, written once.

One control period of a rig, in the order of its signal path::

    command -> delay line -> actuator (dead zone, saturation, lag) -> plant (RK4) -> sensors (noise, encoders,
    velocity estimate) -> reading

:func:`step` is ``step(key, state, command, params) -> (state, reading)``, a pure function in the style of
gymnax, so that a batch of rigs is one ``jax.vmap`` over :class:`RigParams`. Every closed loop of invpend calls
it: the compiled training episode, its success check and deterministic rollout, the validation suite and the
robustness maps (:func:`invpend.rig.variation.closed_loop`), ``simulate``, the Gymnasium, vector and gymnax
environments and the MuJoCo check. They differ only in the arithmetic that carries each stage out, a
:class:`Backend`: JAX inside compiled loops (:data:`JAX`), numba and numpy for one rig in floats
(:data:`invpend.rig.scalar.FLOAT`, the Gymnasium environment), or another engine's plant (MuJoCo).

What is static, known when a loop is traced, is its :class:`Wiring`: which stages the loop holds at all. A stage
a loop does not hold is left out of its graph, so that a rig without an effect computes exactly as it would if
the effect did not exist (see :func:`invpend.rig.plant.is_static_zero`).

The past commands an agent observes are not the rig's: they are the policy's memory of what it sent
(:func:`invpend.envs.task.remember`), as a PID's integral is the PID's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from invpend._jax import jax, jnp
from invpend.errors import InvalidValue
from invpend.rig import actuator, plant
from invpend.rig.params import CONTROL_PERIOD
from invpend.rig.plant import PlantConstants
from invpend.rig.sensing import read_positions, sense

__all__ = ["JAX", "MAX_DELAY", "NUMPY", "Backend", "RigParams", "RigState", "Wiring", "advance", "at_rest",
           "delay_line", "drive", "read", "reset", "sensor_noise", "stack", "step"]

MAX_DELAY = 3
"""The longest delay line, in whole control periods between a command and its force."""


class RigParams(NamedTuple):
    """One rig as simulated, a pytree (stack several along a leading axis to vmap over rigs). Made by
    :func:`invpend.rig.variation.fixed` (given values) or :func:`invpend.rig.variation.draw` (drawn ones)."""

    constants: PlantConstants
    """The plant's and the actuator's constants and the encoders' resolutions (:func:`invpend.rig.plant.constants`)."""
    track_limit: Any
    """The rail's half-length in m."""
    obs_noise: Any
    """Standard deviation of the Gaussian noise on each measured state variable."""
    delay: Any
    """Whole control periods between a command and its force (0 to :data:`MAX_DELAY`)."""


class RigState(NamedTuple):
    """What a rig remembers from one control period to the next."""

    plant: Any
    """The plant's true state (x, x_dot, theta, theta_dot)."""
    motor: Any
    """The actuator's force in N at the period's start (:func:`invpend.rig.actuator.actuate`)."""
    pending: Any
    """The delay line: the last :data:`MAX_DELAY` + 1 commands, newest first."""
    positions: Any
    """The encoders' last reading (x, theta), from which the next velocity estimate is made."""
    applied: Any
    """The force that acted over the last period, after the actuator and the saturation (0 at rest)."""


@dataclass(frozen=True)
class Wiring:
    """Which stages a closed loop holds, fixed when it is traced (hashable: a static argument)."""

    substeps: int = 10
    """RK4 substeps per control period."""
    delayed: bool = False
    """Commands pass the delay line (:attr:`RigParams.delay` periods late)."""
    noisy: bool = False
    """The sensors add :attr:`RigParams.obs_noise` times a standard normal draw to the state."""
    estimate: bool = False
    """The reading is the encoders' positions and velocities estimated from them (:mod:`invpend.rig.sensing`)."""
    dt: float = CONTROL_PERIOD
    """The control period in s (the plant's :attr:`~invpend.rig.params.PlantParams.control_period`)."""

    @classmethod
    def of(cls, plant: Any, **stages: bool) -> Wiring:
        """The wiring of a loop on ``plant`` (a :class:`~invpend.rig.params.PlantParams`): its substeps and control
        period, with the ``stages`` named (``delayed``, ``noisy``, ``estimate``)."""
        return cls(substeps=plant.substeps, dt=plant.control_period, **stages)


class Backend(NamedTuple):
    """The arithmetic that carries the stages out: an array namespace, the actuator and the plant's step."""

    xp: Any
    actuate: Any
    """``(motor, command, constants, dt) -> (motor, force)``: :func:`invpend.rig.actuator.actuate` or its twin."""
    plant_step: Any
    """``(state, force, disturbance, constants, substeps, dt) -> (state, applied force)``."""


JAX = Backend(jnp, actuator.actuate, plant.step)
"""JAX for every stage: traceable, for compiled loops and ``vmap``."""
NUMPY = Backend(np, actuator.actuate_in_numpy, plant.step_in_numpy)
"""numpy for every stage, over a batch of plants whose states are (4, batch): a few periods stepped from Python
without compiling (the fit's held-out predictions)."""


def delay_line(pending: Any, command: Any, params: RigParams, xp: Any = jnp) -> tuple[Any, Any]:
    """Push ``command`` into the line (newest first) and return (the new line, the command that acts now, the one
    of ``params.delay`` periods ago)."""
    pending = xp.concatenate([xp.reshape(xp.asarray(command, pending.dtype), (1,)), pending[:-1]])
    return pending, pending[params.delay]


def read(state: RigState, params: RigParams, wiring: Wiring, noise: Any = None) -> tuple[RigState, Any]:
    """What the sensors give of the rig's plant now: (the rig with the encoders' reading kept for the next
    estimate, the reading).

    :param noise: the sensors' error on each state variable, shape (4,) (:func:`sensor_noise`); None adds none
    """
    measured = state.plant if noise is None else state.plant + noise
    if wiring.estimate:
        reading, positions = sense(state.positions, measured, params.constants, wiring.dt)
        return state._replace(positions=positions), reading
    return state, measured


def sensor_noise(key: Any, params: RigParams, shape: Any = (4,)) -> Any:
    """The sensors' error: :attr:`RigParams.obs_noise` times standard normal draws of ``shape`` from ``key``."""
    return params.obs_noise * jax.random.normal(key, shape, float)


def _noise(key: Any, params: RigParams, wiring: Wiring) -> Any:
    return sensor_noise(key, params) if wiring.noisy and key is not None else None


def at_rest(start: Any, params: RigParams, wiring: Wiring, backend: Backend = JAX) -> RigState:
    """A rig at rest in plant state ``start``, not yet read. The encoders' previous reading is that of ``start``
    itself, so that the first velocity estimate is zero (the rig starts at rest)."""
    xp = backend.xp
    start = xp.asarray(start, dtype=float)
    zero = xp.zeros((), start.dtype)
    first = read_positions(start, params.constants) if wiring.estimate else xp.zeros(2, start.dtype)
    return RigState(start, zero, xp.zeros(MAX_DELAY + 1, start.dtype), first, zero)


def reset(key: Any, start: Any, params: RigParams, wiring: Wiring, noise: Any = None, backend: Backend = JAX
          ) -> tuple[RigState, Any]:
    """A rig at rest in plant state ``start`` and its first reading: (its state, the reading).

    :param key: draws the first reading's sensor noise (with :attr:`Wiring.noisy`); or give ``noise``
    """
    return read(at_rest(start, params, wiring, backend), params, wiring,
                _noise(key, params, wiring) if noise is None else noise)


def drive(state: RigState, command: Any, params: RigParams, wiring: Wiring, disturbance: Any = 0.0,
          backend: Backend = JAX) -> RigState:
    """One control period under ``command`` (N) and a ``disturbance`` force on the cart (N, not saturated): the
    delay line, the actuator and the plant, not yet read. A loop that reads at the start of each period (a
    controller's law right after its reading, so that XLA fuses the two as one expression) calls it beside
    :func:`read`; :func:`advance` is the two in one."""
    c = params.constants
    pending, acting = (delay_line(state.pending, command, params, backend.xp) if wiring.delayed
                       else (state.pending, command))
    motor, force = backend.actuate(state.motor, acting, c, wiring.dt)
    nxt, applied = backend.plant_step(state.plant, force, disturbance, c, wiring.substeps, wiring.dt)
    return RigState(nxt, motor, pending, state.positions, applied)


def advance(state: RigState, command: Any, params: RigParams, wiring: Wiring, disturbance: Any = 0.0, noise: Any = None,
            backend: Backend = JAX) -> Any:
    """One control period, then the sensors' reading with the noise given: (the rig's next state, its reading).
    :func:`step` draws the noise from a key."""
    return read(drive(state, command, params, wiring, disturbance, backend), params, wiring, noise)


def step(key: Any, state: RigState, command: Any, params: RigParams, wiring: Wiring = Wiring(), disturbance: Any = 0.0,
         backend: Backend = JAX) -> Any:
    """One control period of the rig: ``(key, state, command, params) -> (state, reading)``, pure for ``jit``
    and ``vmap``.

    :param key: draws the sensor noise of the reading (with :attr:`Wiring.noisy`; None draws none)
    :param command: the controller's force command in N
    :param wiring: which stages the loop holds (static)
    :param disturbance: a force on the cart in N over the period
    """
    return advance(state, command, params, wiring, disturbance, _noise(key, params, wiring), backend)


def stack(rigs: list[RigParams]) -> RigParams:
    """Several rigs stacked along a leading axis, for ``jax.vmap`` over rigs."""
    return jax.tree_util.tree_map(lambda *leaves: np.stack(leaves), *rigs)


def check_one(params: RigParams, where: str = "params") -> None:
    """Refuse a :class:`RigParams` whose leaves are not one rig's scalars: a stack of rigs passed where one is
    stepped would broadcast every copy's constants into one state, or fail deep in the RK4 step. Shapes are
    known when a loop is traced, so this costs nothing at run time."""
    for name, leaf in [*params.constants._asdict().items(), ("track_limit", params.track_limit),
                       ("obs_noise", params.obs_noise), ("delay", params.delay)]:
        shape = np.shape(leaf)
        if shape != ():
            raise InvalidValue(f"{where}.{name} has shape {shape}, not one rig's scalar: vmap over a stack of rigs "
                               f"(invpend.rig.step.stack) rather than passing the stack")

