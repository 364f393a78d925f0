"""The actuator between the controller's command and the force on the cart, written once.

A command u (N) becomes a force in three stages, in the order of a motor amplifier's signal path:

1. **dead zone** (``force_deadband`` = d): no force for |u| <= d, u -/+ d beyond, as Simulink's Dead Zone
   block (static friction in the motor and gear);
2. **saturation** to +-``force_limit`` (the amplifier's voltage limit);
3. **first-order lag** (``actuator_lag`` = tau): the force f follows the saturated command as
   tau f' = u - f (the motor's electrical and mechanical time constants).

The lag is solved exactly over each control period with the command held: f(T) = u + (f(0) - u) e^(-T/tau).
The plant is given the period's mean force, u + (f(0) - u) (tau/T)(1 - e^(-T/tau)), so the impulse the
cart receives over each period is exact; only its spread inside the 20 ms is not resolved. At the defaults
(no dead zone, no lag) the force is the saturated command exactly, bit for bit.

The actuator's memory is its force at the start of the period, zero at rest. Every closed loop (the
Gymnasium environments, the compiled training episode, the evaluation and the robustness maps) carries
it and calls :func:`actuate` before :func:`invpend.rig.plant.step`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from invpend._jax import jnp
from invpend.rig.params import CONTROL_PERIOD
from invpend.rig.plant import is_static_zero

__all__ = ["actuate", "is_ideal", "stages", "stages_over"]

def is_ideal(c) -> bool:
    """The actuator has neither dead zone nor lag, known when the function is traced (not drawn in it)."""
    return is_static_zero(c.force_deadband) and is_static_zero(c.actuator_lag)


def actuate(motor, command, c, dt=CONTROL_PERIOD):
    """One control period of the actuator: (the motor's force at the period's end, the mean force over it).

    :param motor: the actuator's force in N at the start of the period (0 at rest)
    :param command: the controller's force command in N, held over the period
    :param c: the plant's constants (:func:`invpend.rig.plant.constants`): ``force_deadband``, ``force_limit``
        and ``actuator_lag``
    :param dt: the control period in s
    """
    if is_ideal(c):
        # The command itself, which plant.step saturates. Equal to the stages below bit for bit, but with
        # their arithmetic in the graph XLA contracts the plant's products into fused multiply-adds
        # differently, and the last bits of a run would change for an actuator that does nothing.
        return motor, command
    return stages(motor, command, c, dt)


def stages_over(xp: Any) -> Any:
    """:func:`actuate`'s three stages for any constants (drawn ones too), over the array namespace ``xp``:
    :data:`stages` is them in ``jax.numpy``, and :mod:`invpend.rig.scalar` compiles them over numpy with numba, so
    the actuator is written once."""

    def stages(motor, command, c, dt=CONTROL_PERIOD):
        u = command - xp.minimum(xp.maximum(command, -c.force_deadband), c.force_deadband)
        u = xp.minimum(xp.maximum(u, -c.force_limit), c.force_limit)
        tau = c.actuator_lag
        # 1 - e^(-T/tau) without cancellation at long lags; tau = 0 gives 1 and a mean factor of exactly 0.
        gain = -xp.expm1(-dt / xp.maximum(tau, 1e-12))
        return motor + (u - motor) * gain, u + (motor - u) * (tau / dt * gain)

    return stages


stages = stages_over(jnp)
"""The actuator's stages in ``jax.numpy``: ``stages(motor, command, c, dt) -> (motor, mean force)``."""
_numpy_stages = stages_over(np)


def actuate_in_numpy(motor, command, c, dt=CONTROL_PERIOD):
    """:func:`actuate` in numpy, over any batch of actuators."""
    return (motor, command) if is_ideal(c) else _numpy_stages(motor, command, c, dt)
