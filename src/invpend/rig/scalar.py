"""The plant of :mod:`invpend.rig.plant` for one plant in plain float64, compiled by numba: the Gymnasium
environment's step, where a compiled JAX call per step would cost more in dispatch than in arithmetic.

Nothing here restates the physics: numba compiles :func:`invpend.rig.plant.accelerations`, the RK4 step of
:func:`invpend.rig.plant.runge_kutta` and the actuator's stages of :func:`invpend.rig.actuator.stages_over` as they
are, each given what it computes over (the float derivatives, numpy); this module only binds them to
``math.sin``/``math.cos``/``math.tanh`` and numpy. ``tests/rig/test_plant.py`` checks that both paths agree to
1e-10 over random trajectories. numba caches the compiled code on disk, so a new process pays for
compiling once.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from invpend.errors import InvalidValue, real_number, shown, whole_number
from invpend.rig import actuator, plant
from invpend.rig import step as rig
from invpend.rig.params import CONTROL_PERIOD, PlantParams

__all__ = ["FLOAT", "actuate", "constants", "float_rig", "step"]

_accelerations = numba.njit(cache=True)(plant.accelerations)


@numba.njit(cache=True)
def _derivatives(s: np.ndarray, total: float, c: plant.PlantConstants) -> np.ndarray:
    force = total - c.coulomb_friction * math.tanh(s[1] / c.coulomb_speed)  # as plant.derivatives does
    x_ddot, theta_ddot = _accelerations(s[1], math.sin(s[2]), math.cos(s[2]), s[3], force, c)
    return np.array([s[1], x_ddot, s[3], theta_ddot])


# plant's RK4 over the float derivatives above, and the actuator's stages over numpy: the same code, compiled
_rk4 = numba.njit(cache=True)(plant.runge_kutta(_derivatives))
_actuate = numba.njit(cache=True)(actuator.stages_over(np))


@numba.njit(cache=True)
def _step(state: np.ndarray, force: float, disturbance: float, c: plant.PlantConstants, substeps: int,
          dt: float) -> tuple[np.ndarray, float]:
    applied = min(max(force, -c.force_limit), c.force_limit)
    total = applied + disturbance
    h = dt / substeps
    s = state
    for _ in range(substeps):
        s = _rk4(s, total, c, h)
    return s, applied


def constants(params: PlantParams) -> plant.PlantConstants:
    """The plant's constants as Python floats, the form the compiled step takes."""
    return plant.PlantConstants(*(float(v) for v in plant.constants(params)))


def actuate(motor: float, command: float, c: plant.PlantConstants, dt: float = CONTROL_PERIOD) -> tuple[float, float]:
    """:func:`invpend.rig.actuator.actuate` for one plant in floats: (motor force at the period's end, mean force)."""
    if actuator.is_ideal(c):
        # as actuator.actuate does: an ideal actuator passes the command on (saturated here, as its stages would
        # give it bit for bit), without the compiled call, which would cost the environment's step a fifth
        limit = float(c.force_limit)
        return motor, min(max(float(command), -limit), limit)
    return _actuate(float(motor), float(command), c, float(dt))


def step(state: np.ndarray, force: float, disturbance: float, c: plant.PlantConstants, substeps: int = 10,
         dt: float = CONTROL_PERIOD) -> tuple[np.ndarray, float]:
    """:func:`invpend.rig.plant.step` for one plant: (next state, applied force after saturation).

    :param state: float64 array (x, x_dot, theta, theta_dot)
    :param c: constants from :func:`constants`
    """
    return _step(state, float(force), float(disturbance), c, int(substeps), float(dt))


FLOAT = rig.Backend(np, actuate, step)
"""The rig's stages for one rig in floats (:func:`invpend.rig.step.step` with ``backend=FLOAT``): numpy, and the
actuator and plant compiled by numba. The Gymnasium environment steps its rig with it."""


def float_rig(params: PlantParams, obs_noise: float = 0.0, action_delay: int = 0) -> tuple[rig.RigParams, rig.Wiring]:
    """One rig in floats for :data:`FLOAT`: (its parameters, the stages it holds), for the Gymnasium environment
    and :func:`invpend.evaluation.simulate.simulate`."""
    if not isinstance(params, PlantParams):
        raise InvalidValue(f"params must be a PlantParams, got {shown(params)}")
    obs_noise = real_number("obs_noise", obs_noise)
    action_delay = whole_number("action_delay", action_delay, 0, rig.MAX_DELAY)
    wiring = rig.Wiring.of(params, delayed=action_delay > 0, noisy=obs_noise > 0, estimate=params.has_encoders)
    return rig.RigParams(constants(params), params.track_limit, float(obs_noise), np.int32(action_delay)), wiring
