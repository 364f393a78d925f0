"""LQR balance control, and energy swing-up with an LQR catch (both beyond the paper).

LQR uses the reward's own weights (paper Eq. 20): near upright the reward is
``-0.1 (5 theta^2 + x^2 + 0.05 u^2)``, so Q = diag(1, 0, 5, 0) on (x, x_dot, theta, theta_dot) and
R = 0.05 make LQR the optimal balance controller for the paper's cost in the linear region.

The swing-up follows Astrom & Furuta, "Swinging up a pendulum by energy control", Automatica 36
(2000): the pole's energy relative to the hinge, ``E = 1/2 (J_c + m l^2) theta_dot^2 + m g l (cos
theta - 1)``, is zero upright at rest and changes as ``dE/dt = -m l cos(theta) theta_dot x_ddot``
(without pivot friction). Commanding ``x_ddot = k_E E sign(theta_dot cos theta)`` drives E to zero;
a PD term on the cart keeps it near the centre. The commanded acceleration is turned into a force
through the plant's own equations, and LQR takes over inside a catch region near upright.
"""

from __future__ import annotations

import control
import numpy as np

from invpend._jax import float64, jnp
from invpend.controllers.base import LawController
from invpend.envs.task import TaskConfig, wrap_angle
from invpend.rig.params import PlantParams
from invpend.rig.plant import constants, force_for_cart_acceleration, linearise

_REWARD = TaskConfig()
PAPER_Q = (_REWARD.x_weight, 0.0, _REWARD.theta_weight, 0.0)
"""LQR's weights on (x, x_dot, theta, theta_dot): the reward's, from :class:`~invpend.envs.task.TaskConfig` (its
overall factor ``reward_scale`` scales Q and R alike and leaves the gain as it is)."""
PAPER_R = _REWARD.force_weight
"""LQR's weight on the force: the reward's."""


def lqr_gain(params: PlantParams, q=PAPER_Q, r: float = PAPER_R) -> np.ndarray:
    """The continuous-time LQR gain K (shape (4,)) of u = -K s for the plant linearised upright
    (python-control's ``lqr``)."""
    a, b = linearise(params)
    gain, _, _ = control.lqr(a, b, np.diag(np.asarray(q, dtype=np.float64)), np.array([[float(r)]]))
    return np.asarray(gain).reshape(4)


def closed_loop_eigenvalues(params: PlantParams, gain: np.ndarray) -> np.ndarray:
    a, b = linearise(params)
    return np.linalg.eigvals(a - b @ gain.reshape(1, 4))


class LQR(LawController):
    """u = -K (x, x_dot, wrap(theta), theta_dot), saturated.

    :param params: the plant, linearised upright
    :param q: state weights on (x, x_dot, theta, theta_dot) (default: the reward's, (1, 0, 5, 0))
    :param r: force weight (default: the reward's, 0.05)
    """

    name = "lqr"

    def __init__(self, params: PlantParams = PlantParams(), q=PAPER_Q, r: float = PAPER_R):
        self.params = params
        self.gain = lqr_gain(params, q, r)
        self.force_limit = params.force_limit

        self.reset()

    def law(self):
        gain, limit = jnp.asarray(self.gain), self.force_limit

        def lqr(memory, state):
            s = state.at[2].set(wrap_angle(state[2]))
            return memory, jnp.clip(-jnp.dot(gain, s), -limit, limit)

        return lqr


class EnergySwingUp(LawController):
    """Energy pumping towards the upright energy, a cart-centring term, and an LQR catch.

    :param params: the plant
    :param energy_gain: k_E in (m/s^2)/J
    :param max_acceleration: the commanded cart acceleration is clipped to +-this (m/s^2)
    :param centring: (k_x, k_v): the PD term -k_x x - k_v x_dot added to the commanded acceleration
    :param catch_angle: LQR takes over when |wrap(theta)| < catch_angle (rad) ...
    :param catch_energy: ... and |E| < catch_energy * 2 m g l
    """

    name = "energy-lqr"

    def __init__(
        self,
        params: PlantParams = PlantParams(),
        energy_gain: float = 40.0,
        max_acceleration: float = 18.0,
        centring: tuple[float, float] = (4.0, 3.0),
        catch_angle: float = 0.5,
        catch_energy: float = 0.5,
        q=PAPER_Q,
        r: float = PAPER_R,
    ):
        self.params = params
        self.lqr = LQR(params, q, r)
        self.energy_gain = energy_gain
        self.max_acceleration = max_acceleration
        self.centring = centring
        self.catch_angle = catch_angle
        self.catch_energy = catch_energy
        p = params
        self._inertia = p.pole_centroid_inertia + p.pole_mass * p.pole_half_length**2
        self._mgl = p.pole_mass * p.gravity * p.pole_half_length
        self._constants = constants(p)
        self.reset()

    def initial_memory(self):
        return jnp.bool_(False)  # caught: LQR has taken over

    @property
    def caught(self) -> bool:
        return bool(self._memory)

    def pole_energy(self, state):
        """The pole's energy relative to upright at rest, in J (zero there)."""
        return 0.5 * self._inertia * state[3] ** 2 + self._mgl * (jnp.cos(state[2]) - 1.0)

    @float64
    def force_for_acceleration(self, state, x_ddot: float) -> float:
        """The cart force that gives cart acceleration ``x_ddot`` at ``state`` (the plant's own equations)."""
        return float(force_for_cart_acceleration(jnp.asarray(state, dtype=float), x_ddot, self._constants))

    def law(self):
        lqr = self.lqr.law()
        c, limit, k_e, a_max = self._constants, self.params.force_limit, self.energy_gain, self.max_acceleration
        k_x, k_v = self.centring
        catch_angle, catch_energy = self.catch_angle, self.catch_energy * 2 * self._mgl

        def energy_lqr(caught, state):
            theta = wrap_angle(state[2])
            energy = self.pole_energy(state)
            near = (jnp.abs(theta) < catch_angle) & (jnp.abs(energy) < catch_energy)
            lost = jnp.abs(theta) > 2 * catch_angle  # lost it: pump again
            caught = near | (caught & ~lost)
            sign = jnp.where(state[3] * jnp.cos(theta) >= 0, 1.0, -1.0)  # sign(0) = +1 starts the swing from rest
            accel = jnp.clip(k_e * energy * sign - k_x * state[0] - k_v * state[1], -a_max, a_max)
            pump = jnp.clip(force_for_cart_acceleration(state, accel, c), -limit, limit)
            return caught, jnp.where(caught, lqr(0.0, state)[1], pump)

        return energy_lqr
