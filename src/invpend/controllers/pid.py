"""The paper's dual-loop PID (section 4.1): a displacement loop and an angle loop, summed.

With the plant's sign conventions (``docs/task.md``) the force that balances the plant from upright is::

    u = (Kp_x x + Ki_x int(x) + Kd_x x_dot) + (Kp_t theta + Ki_t int(theta) + Kd_t theta_dot)

with (16, 5, 3) for displacement and (125, 20, 6) for the angle, saturated at the force limit. The
derivative terms use the measured velocities; the integrals are forward-Euler sums over the
control period. theta is wrapped to (-pi, pi] first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from invpend._jax import namespace
from invpend.controllers.base import Law, LawController
from invpend.envs.task import wrap_angle
from invpend.rig.params import CONTROL_PERIOD, PlantParams


@dataclass(frozen=True)
class PIDGains:
    kp: float
    ki: float
    kd: float


class DualLoopPID(LawController):
    """:param displacement: gains of the cart-position loop (paper: 16, 5, 3)
    :param angle: gains of the pole-angle loop (paper: 125, 20, 6)
    :param force_limit: saturation in N
    :param dt: the control period in s
    """

    name = "pid"

    def __init__(
        self,
        displacement: PIDGains = PIDGains(16.0, 5.0, 3.0),
        angle: PIDGains = PIDGains(125.0, 20.0, 6.0),
        force_limit: float = PlantParams.force_limit,
        dt: float = CONTROL_PERIOD,
    ):
        self.displacement, self.angle = displacement, angle
        self.force_limit, self.dt = force_limit, dt
        self.reset()

    def initial_memory(self) -> np.ndarray:
        return np.zeros(2)  # the integrals of x and of theta

    def full_force(self) -> float:
        return float(self.force_limit)

    def law(self) -> Law:
        d, a, dt, limit = self.displacement, self.angle, self.dt, self.force_limit

        def pid(integrals: Any, state: Any) -> tuple[Any, Any]:
            xp = namespace(state)
            x, x_dot, theta_dot = state[0], state[1], state[3]
            theta = wrap_angle(state[2])
            u = (d.kp * x + d.ki * integrals[0] + d.kd * x_dot) + (
                a.kp * theta + a.ki * integrals[1] + a.kd * theta_dot)
            return integrals + dt * xp.stack([x, theta]), xp.clip(u, -limit, limit)

        return pid

    @property
    def int_x(self) -> float:
        return float(self._memory[0])

    @property
    def int_theta(self) -> float:
        return float(self._memory[1])
