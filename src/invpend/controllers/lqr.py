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

import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from invpend._jax import float64, jax, jnp, namespace
from invpend.controllers.base import Law, LawController
from invpend.envs.guard import GuardNumbers, guard
from invpend.envs.task import TaskConfig, angle_wrapped, wrap_angle
from invpend.errors import InvalidValue
from invpend.rig.params import CONTROL_PERIOD, PlantParams
from invpend.rig.plant import PlantConstants, constants, force_for_cart_acceleration, linearise

_REWARD = TaskConfig()
PAPER_Q = (_REWARD.x_weight, 0.0, _REWARD.theta_weight, 0.0)
"""LQR's weights on (x, x_dot, theta, theta_dot): the reward's, from :class:`~invpend.envs.task.TaskConfig` (its
overall factor ``reward_scale`` scales Q and R alike and leaves the gain as it is)."""
PAPER_R = _REWARD.force_weight
"""LQR's weight on the force: the reward's."""


def lqr_gain(params: PlantParams, q: Sequence[float] = PAPER_Q, r: float = PAPER_R, period: float | None = None
             ) -> np.ndarray:
    """The LQR gain K (shape (4,)) of u = -K s for the plant linearised upright: the continuous-time design
    (python-control's ``lqr``), or with ``period`` the sampled one (:func:`lqr_solution`)."""
    return lqr_solution(params, q, r, period)[0]


def lqr_solution(params: PlantParams, q: Sequence[float] = PAPER_Q, r: float = PAPER_R,
                 period: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(K, S): :func:`lqr_gain` and the Riccati solution S, whose ``s^T S s`` is the linear closed loop's
    cost-to-go and falls along its every trajectory (a Lyapunov function).

    Without ``period``, what python-control's ``lqr`` computes without slycot, ``S = solve_continuous_are(A, B, Q, R)``
    and ``K = R^-1 B^T S``, called directly: importing python-control costs a command more than a second, and its
    matplotlib (``tests/controllers/test_controllers.py`` checks that the two agree to the last bit).

    With ``period`` (s), the sampled-data design of MATLAB's ``lqrd``: the gain of the command held over each period
    (a zero-order hold) that minimises the same continuous cost ``integral of s^T Q s + r u^2``, exactly, with
    ``s^T S s`` its cost-to-go at the sampling instants (Franklin, Powell and Workman, *Digital Control of Dynamic
    Systems*, 3rd ed., 1998, chapter 9). The hold's sampled plant and cost come from one matrix exponential (Van
    Loan, "Computing integrals involving the matrix exponential", IEEE Trans. Automatic Control 23, 1978). It tends to
    the continuous design as the period shrinks (11 % smaller gains at 20 ms on the paper's plant).
    """
    a, b = linearise(params)
    weights, cost = np.diag(np.asarray(q, dtype=np.float64)), np.array([[float(r)]])
    if period is None:
        riccati = scipy.linalg.solve_continuous_are(a, b, weights, cost)
        gain = np.linalg.solve(cost, b.T @ riccati)
        return gain.reshape(4), riccati
    plant_d, input_d, weights_d, cross_d, cost_d = sampled_plant_and_cost(a, b, weights, cost, period)
    riccati = scipy.linalg.solve_discrete_are(plant_d, input_d, weights_d, cost_d, s=cross_d)
    gain = np.linalg.solve(cost_d + input_d.T @ riccati @ input_d, input_d.T @ riccati @ plant_d + cross_d.T)
    return gain.reshape(4), riccati


def sampled_plant_and_cost(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, period: float
                           ) -> tuple[np.ndarray, ...]:
    """``(A_d, B_d, Q_d, N_d, R_d)``: ``s' = A_d s + B_d u`` with ``u`` held over ``period``, and the continuous cost
    over one period, ``s^T Q_d s + 2 s^T N_d u + u^T R_d u``, by Van Loan's block exponential."""
    n, m = b.shape
    held = np.zeros((n + m, n + m))
    held[:n, :n], held[:n, n:] = a, b
    weights = scipy.linalg.block_diag(q, r)
    blocks = scipy.linalg.expm(np.block([[-held.T, weights], [np.zeros_like(held), held]]) * period)
    transition = blocks[n + m:, n + m:]
    sampled = transition.T @ blocks[:n + m, n + m:]
    sampled = (sampled + sampled.T) / 2
    return transition[:n, :n], transition[:n, n:], sampled[:n, :n], sampled[:n, n:], sampled[n:, n:]


def _period(params: PlantParams, sampled: bool) -> float | None:
    return params.control_period if sampled else None


def closed_loop_eigenvalues(params: PlantParams, gain: np.ndarray) -> np.ndarray:
    a, b = linearise(params)
    return np.linalg.eigvals(a - b @ gain.reshape(1, 4))


def held_spectral_radius(params: PlantParams, gain: np.ndarray) -> float:
    """The largest magnitude of the linear loop's poles with ``u = -K s`` held over the plant's control period (a
    zero-order hold): below 1 the held loop is stable."""
    a, b = linearise(params)
    plant_d, input_d, *_ = sampled_plant_and_cost(a, b, np.zeros((4, 4)), np.zeros((1, 1)), params.control_period)
    return float(np.max(np.abs(np.linalg.eigvals(plant_d - input_d @ gain.reshape(1, 4)))))


class LQR(LawController):
    """u = -K (x, x_dot, wrap(theta), theta_dot), saturated.

    :param params: the plant, linearised upright
    :param q: state weights on (x, x_dot, theta, theta_dot) (default: the reward's, (1, 0, 5, 0))
    :param r: force weight (default: the reward's, 0.05)
    :param sampled: designed at the plant's ``control_period`` (MATLAB's ``lqrd``, :func:`lqr_solution`) rather than
        in continuous time. Both hold the plant over the periods of real rigs (up to 50 ms, the sampled loop's slowest
        pole within 0.2 % of the other's on the paper's plant and the real rig's fit); at 150 ms only the sampled one
        does (``tests/controllers/test_controllers.py``)
    :raises InvalidValue: the continuous design's loop, held over the plant's period, is unstable
    """

    name = "lqr"

    def __init__(self, params: PlantParams = PlantParams(), q: Sequence[float] = PAPER_Q, r: float = PAPER_R,
                 sampled: bool = False) -> None:
        self.params = params
        self.gain, self.riccati = lqr_solution(params, q, r, _period(params, sampled))
        # what a careful engineer checks of a continuous design before running it sampled (the sampled design's held
        # loop is stable by construction)
        radius = 0.0 if sampled else held_spectral_radius(params, self.gain)
        if radius >= 1.0:
            raise InvalidValue(f"LQR's continuous design does not hold this plant at a control period of "
                               f"{params.control_period * 1000:g} ms (its held loop's largest pole {radius:.3g}, "
                               f"outside the unit circle): lqrd and energy-lqrd design at the period")
        self.force_limit = params.force_limit

        self.reset()

    def law(self) -> Law:
        gain, limit = self.gain, self.force_limit

        def lqr(memory: Any, state: Any) -> tuple[Any, Any]:
            xp = namespace(state)
            return memory, xp.clip(-xp.dot(gain, angle_wrapped(state)), -limit, limit)

        return lqr


class EnergySwingUp(LawController):
    """Energy pumping towards the upright energy, a cart-centring term, and an LQR catch.

    :param params: the plant
    :param energy_gain: k_E in (m/s^2)/J
    :param max_acceleration: the commanded cart acceleration is clipped to +-this (m/s^2)
    :param centring: (k_x, k_v): the PD term -k_x x - k_v x_dot added to the commanded acceleration
    :param catch_angle: LQR takes over when |wrap(theta)| < catch_angle (rad) ...
    :param catch_energy: ... and |E| < catch_energy * 2 m g l
    :param sampled: the catch designed at the plant's control period (:class:`LQR`)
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
        q: Sequence[float] = PAPER_Q,
        r: float = PAPER_R,
        sampled: bool = False,
    ) -> None:
        self.params = params
        self.lqr = LQR(params, q, r, sampled)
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

    def initial_memory(self) -> np.bool_:
        return np.bool_(False)  # caught: LQR has taken over

    @property
    def caught(self) -> bool:
        return bool(self._memory)

    def pole_energy(self, state: Any) -> Any:
        """The pole's energy relative to upright at rest, in J (zero there)."""
        return 0.5 * self._inertia * state[3] ** 2 + self._mgl * (namespace(state).cos(state[2]) - 1.0)

    def force_for_acceleration(self, state: ArrayLike, x_ddot: float) -> float:
        """The cart force that gives cart acceleration ``x_ddot`` at ``state`` (the plant's own equations)."""
        return float(force_for_cart_acceleration(np.asarray(state, dtype=np.float64), float(x_ddot), self._constants))

    def law(self) -> Law:
        k_x, k_v = self.centring
        return energy_law(self._constants, self.params.force_limit, self._inertia, self._mgl, self.lqr.law(),
                          self.energy_gain, self.max_acceleration, k_x, k_v, self.catch_angle, self.catch_energy)


def energy_law(c: PlantConstants, limit: Any, inertia: Any, mgl: Any, lqr: Law, k_e: Any, a_max: Any, k_x: Any,
               k_v: Any, catch_angle: Any, catch_energy: Any) -> Law:
    """:class:`EnergySwingUp`'s law ``(caught, state) -> (caught, force)`` from its numbers (floats, or JAX values
    when :func:`design_for_rail` tries many at once) and the catch's law ``lqr``."""
    catch_energy = catch_energy * 2 * mgl

    def energy_lqr(caught: Any, state: Any) -> tuple[Any, Any]:
        xp = namespace(state)
        theta = wrap_angle(state[2])
        energy = 0.5 * inertia * state[3] ** 2 + mgl * (xp.cos(state[2]) - 1.0)
        near = (xp.abs(theta) < catch_angle) & (xp.abs(energy) < catch_energy)
        lost = xp.abs(theta) > 2 * catch_angle  # lost it: pump again
        caught = near | (caught & ~lost)
        sign = xp.where(state[3] * xp.cos(theta) >= 0, 1.0, -1.0)  # sign(0) = +1 starts the swing from rest
        accel = xp.clip(k_e * energy * sign - k_x * state[0] - k_v * state[1], -a_max, a_max)
        pump = xp.clip(force_for_cart_acceleration(state, accel, c), -limit, limit)
        return caught, xp.where(caught, lqr(0.0, state)[1], pump)

    return energy_lqr


PAPER_RAIL = PlantParams().track_limit
"""The paper's rail (half-length, m): on it and longer ones the classic swing-up has room enough."""
RAIL_MARGIN = 0.15
"""The share of the rail a rail-aware swing-up keeps free on its model, for the model's error."""
ENERGY_PUMP = -0.5
"""Above this share of 2 m g l (the pole above the horizontal) the rail-aware swing-up pumps with the cart's
acceleration itself, in phase with theta_dot cos(theta) (Astrom and Furuta 2000), not through a position reference.
Above the horizontal the pole turns faster than the cart follows a reference from one end of its swing to the other:
the reference's energy came and went within a swing (on a MuJoCo rig, from -0.3 to -0.8 of 2 m g l in half a second),
and whether a pass reached the top turned on small differences. On the 16 rigs of ``bench/rail_designs.py`` from five
starts each it held 80 of 80 runs in invpend and in MuJoCo, up in a median 4.8 and 4.9 s, where the position reference
to the top held 79 and 78, in 7.9 and 7.4 s; with a softer pump (:data:`PUMP_SHARPNESS` 4) a switch at -0.3 or -0.7
held 75 and 76 of the 80 in invpend. The same law brakes a pole spinning over the top after a missed catch."""
PUMP_SHARPNESS = 10.0
"""The acceleration pump's ``a_max tanh(PUMP_SHARPNESS (E / 2 m g l - target))``: at a tenth of 2 m g l off the target,
three quarters of ``a_max``. Softer (4) left a pole swinging 0.55 rad short of the top for the rest of a run, the pump's
push there no more than the friction took (a MuJoCo rig); sharper (20) held 78 of the 80 runs."""
GUARD_MARGIN = 0.03
"""m before the rail's end at which the rail-aware swing-up's guard means the cart to stand: more than a period's
travel at 1.5 m/s, inside the room :data:`RAIL_MARGIN` leaves on the shortest rails ..."""
GUARD_BRAKING = 0.2
"""... braking at this share of the force limit over the cart's and pole's mass: less than the training guard counts
on (:data:`~invpend.envs.guard.BRAKING`), for a pole that falls from a lost catch pushes the cart on. Rig 5 of
``bench/own_rig.py --drawn 12`` in MuJoCo, whose catches the fitted model loses twice: at 0.5 (one log of 20 s) its
cart stopped 4 cm past the rail's end, at 0.3 (two of 10 s) 6 mm past."""
REST_ENERGY = 0.995
"""Below this share of the hanging energy (a swing of up to 0.14 rad) the pole counts as at rest, and the rail-aware
swing-up's reference is +-A in a square wave at the hanging pole's natural frequency, whatever the pole's motion: it
starts the swing however strong the friction, and grows it at resonance to where the smooth sign's feedback pumps.
A constant +A instead (before) could leave the pole swinging just inside the threshold after the first push, the cart
held at +A; where the cart's dry friction sticks it stays there and pumps nothing (the long pole of
``tests/identify/test_identify.py`` in MuJoCo with a threshold of 0.98; two of the twelve rigs of ``bench/own_rig.py
--drawn 12`` in MuJoCo with 0.995, heavy poles whose first push left them swinging 0.07 to 0.1 rad, for the whole 30
s). A lower threshold (0.9999, 0.02 rad) ends the lock but gives the smooth sign's steep middle a swing of a few
hundredths of a radian, where on some rigs the cart and the pole chatter at 4 Hz instead of swinging."""
RAIL_GRID = {"energy_gain": (0.5, 2.0), "max_acceleration": (8.0, 25.0), "position_gain": (80.0, 160.0),
             "velocity_gain": (12.0, 25.0), "amplitude": (0.08, 0.12, 0.16, 0.2), "catch_level": (3.0,),
             "energy_target": (0.0, 0.1)}
"""The gains :func:`design_for_rail` tries (every combination); the amplitude as a share of 0.4 m, scaled to the
rail."""
MODEL_VARIANTS = ({"cart_mass": 0.95}, {"cart_mass": 1.05}, {"pole_mass": 0.95, "pole_half_length": 0.97},
                  {"pole_mass": 1.05, "pole_half_length": 1.03}, {"cart_friction": 0.8, "coulomb_friction": 0.8},
                  {"cart_friction": 1.2, "coulomb_friction": 1.2},
                  {"pivot_friction": 0.5, "actuator_lag": 0.8, "force_deadband": 0.8},
                  {"pivot_friction": 2.0, "actuator_lag": 1.2, "force_deadband": 1.2},
                  {"coulomb_friction": 1.5, "force_deadband": 1.5},
                  {"start": 0.02}, {"start": -0.02})
"""The model's variants a design should hold on as well: masses off by 5 %, the pole's length by 3 %, the cart's
frictions, the actuator and the hinge by 20 % to a factor 2 (about the spread of an identification from 20 s of data
on MuJoCo's rigs), dry friction and dead zone half again as strong (what a rig's sticking friction does to a model
without stiction), and the pole starting 0.02 rad off hanging (``start``): the switching law is sensitive to small
differences, and a design that holds the model alone may not hold the rig. The hinge's stronger variant is at least
:data:`HINGE_SPREAD` above the model's (:func:`model_variant`)."""
HINGE_SPREAD = 0.002
"""N*m*s: how much more hinge friction than its model a design must also pump against. A fit often finds none where a
rig has some (on MuJoCo's rigs, whose dry friction sticks, fits of 20 s set it to zero, with an upper end of about
0.0015), and twice zero is zero; the hinge friction of real rigs is 0.0005 to 0.002."""


def model_variant(params: PlantParams, factors: dict) -> PlantParams:
    """``params`` with each field of :data:`MODEL_VARIANTS`' ``factors`` scaled (``start`` is the run's, not the
    plant's); a larger hinge friction is at least :data:`HINGE_SPREAD` larger."""
    values = {k: getattr(params, k) * f for k, f in factors.items() if k != "start"}
    if factors.get("pivot_friction", 1.0) > 1.0:
        values["pivot_friction"] = max(values["pivot_friction"], params.pivot_friction + HINGE_SPREAD)
    return params.replace(**values)


class RailSwingUp(LawController):
    """Energy swing-up on a short rail. Below the horizontal the cart follows a position reference
    ``A sat(-k_E E s)``, with ``s`` a smooth sign of ``theta_dot cos(theta)``, through a PD on its position
    (``k_x (ref - x) - k_v x_dot``, clipped to +-a_max): the cart swings between -A and A instead of travelling,
    which a rail of 0.8 to 1.5 m needs (bounding the position is Chatterjee, Patra and Joshi, "Swing-up and
    stabilization of a cart-pendulum system under restricted cart track length", Systems & Control Letters 47,
    2002). Above it (:data:`ENERGY_PUMP`) the cart's acceleration itself pumps, bounded to +-a_max, as in Åström and
    Furuta 2000, with a weak centring, which also brakes a pole spinning after a missed catch. From rest a square
    wave at the pole's natural frequency starts the swing (:data:`REST_ENERGY`); LQR catches it near upright where
    its cost-to-go keeps the cart on the rail; beneath it all a guard of the rail's ends (:data:`GUARD_MARGIN`)
    brakes a cart that could no longer stop. The gains come from :func:`design_for_rail`, which tries
    :data:`RAIL_GRID` on the model and its variants.

    :param params: the rig's model (its ``track_limit`` is the rail)
    :param gains: the design (default: :func:`design_for_rail` of ``params``)
    :param sampled: the catch designed at the rig's control period (:class:`LQR`)
    """

    name = "energy-lqr"

    def __init__(self, params: PlantParams, gains: dict | None = None, sampled: bool = False) -> None:
        self.params = params
        self.gains = dict(gains if gains is not None else design_for_rail(params, sampled=sampled))
        self.lqr = LQR(params, rail_weights(params), sampled=sampled)
        self.riccati = self.lqr.riccati
        self.reset()

    def initial_memory(self) -> tuple:
        return np.bool_(False), np.int32(0)  # caught, and the control periods since the start

    def law(self) -> Law:
        g = self.gains
        level = catch_value(self.riccati, self.params.track_limit, g["catch_level"])
        return rail_law(constants(self.params), self.lqr.law(), g["energy_gain"], g["max_acceleration"],
                        g["position_gain"], g["velocity_gain"], g["amplitude"], g["energy_target"],
                        self.riccati, level, self.params.track_limit, dt=self.params.control_period)


def catch_value(riccati: np.ndarray, track_limit: float, level: float) -> float:
    """The cost-to-go below which LQR catches: ``level`` times the largest whose level set keeps the linear closed
    loop's cart within the margin of the rail, ``(room)^2 / (S^-1)_11`` (on the set ``s^T S s <= c``, |x| is at most
    ``sqrt(c (S^-1)_11)``, and the set is never left)."""
    room = (1 - RAIL_MARGIN) * track_limit
    return float(level * room**2 / np.linalg.inv(riccati)[0, 0])


def rail_weights(params: PlantParams) -> tuple:
    """The catch's LQR weights on a short rail: the reward's, with the weight on x scaled by Bryson's rule
    (1 / x_max^2) from the paper's rail to this one, so that the balance keeps to the rail as the reward's
    weights keep to the paper's."""
    return (PAPER_Q[0] * (PAPER_RAIL / params.track_limit) ** 2, *PAPER_Q[1:])


def rail_law(c: PlantConstants, lqr: Law, k_e: Any, a_max: Any, k_x: Any, k_v: Any, amplitude: Any, energy_target: Any,
             riccati: Any, catch_value: Any, track_limit: Any, catch_angle: float = 0.5,
             dt: float = CONTROL_PERIOD) -> Law:
    """:class:`RailSwingUp`'s law from the plant's constants ``c`` (:func:`invpend.rig.plant.constants`) and its gains
    (numbers, or JAX values when :func:`design_for_rail` tries many plants and gains in one compiled program). LQR
    catches where its cost-to-go ``s^T S s`` (``riccati`` S) is below ``catch_value`` (:func:`catch_value`): where
    its balance keeps the cart on the rail, not merely where the pole is near upright. Beneath both, the guard of
    the rail's ends (:func:`invpend.envs.guard.guard`, :data:`GUARD_MARGIN` before ``track_limit``) brakes a cart
    that could no longer stop: a catch lost on a rig the model misses drives the cart off the rail otherwise."""
    inertia = c.pole_centroid_inertia + c.pole_mass * c.pole_half_length**2
    mgl = c.pole_mass * c.gravity * c.pole_half_length
    limit = c.force_limit
    rail = GuardNumbers(c.force_limit, c.cart_mass, c.pole_mass, track_limit)

    def rail_lqr(memory: Any, state: Any) -> tuple[Any, Any]:
        caught, periods = memory
        xp = namespace(state)
        s = angle_wrapped(state)
        theta = s[2]
        energy = 0.5 * inertia * state[3] ** 2 + mgl * (xp.cos(state[2]) - 1.0)
        near = (xp.abs(theta) < catch_angle) & (s @ riccati @ s < catch_value)
        caught = near | (caught & ~(xp.abs(theta) > 2 * catch_angle))
        # a smooth sign: the hanging pole's own small motion must not make the reference chatter. Near rest
        # (REST_ENERGY) a square wave at the pole's natural frequency, +1 first, starts and grows the swing
        resonance = xp.where(xp.sin(xp.sqrt(mgl / inertia) * periods * dt) >= 0, 1.0, -1.0)
        sign = xp.where(energy < -REST_ENERGY * 2 * mgl, resonance, xp.tanh(state[3] * xp.cos(theta) / 0.1))
        # pumping towards a little above the upright energy (energy_target times 2 m g l): the pole then passes the
        # top with some speed rather than creeping up to it, which hinge friction would stop short of
        reference = xp.clip(-k_e * (energy - energy_target * 2 * mgl) * sign, -amplitude, amplitude)
        accel = k_x * (reference - state[0]) - k_v * state[1]
        # above the horizontal (ENERGY_PUMP) the cart's acceleration itself, in phase with theta_dot cos(theta)
        # (dE/dt = -m l cos(theta) theta_dot x_ddot), pumps towards the target or brakes a pole spinning past it; a
        # weak centring keeps the cart near the middle, and the guard below keeps it off the rail's ends
        energetic = a_max * sign * xp.tanh(PUMP_SHARPNESS * (energy / (2 * mgl) - energy_target))
        energetic = energetic - 0.1 * (k_x * state[0] + k_v * state[1])
        accel = xp.clip(xp.where(energy > ENERGY_PUMP * 2 * mgl, energetic, accel), -a_max, a_max)
        pump = xp.clip(force_for_cart_acceleration(state, accel, c), -limit, limit)
        # the balance with the model's dry friction compensated (the pump's force has it: the plant's equations give
        # it), then an inverse dead zone on either: smooth signs, so that a command near zero does not chatter. The
        # balance's small corrections would otherwise vanish in the two
        balance = lqr(0.0, state)[1] + c.coulomb_friction * xp.tanh(state[1] / 0.02)
        force = limit * guard(xp.where(caught, balance, pump) / limit, state, rail, xp, GUARD_MARGIN, GUARD_BRAKING)
        force = force + c.force_deadband * xp.tanh(force / 0.05)
        return (caught, periods + 1), xp.clip(force, -limit, limit)

    return rail_lqr


def _rail_trial(params: PlantParams, riccati: Any, steps: int) -> Callable:
    """``run(gains, rig, lqr gain, start offset, encoders) -> (largest |x|, the last step the pole was down)``: one
    run of :class:`RailSwingUp` from hanging with the gains of :data:`RAIL_GRID` (a row of its product) on a rig."""
    from invpend.rig.variation import closed_loop

    names = tuple(RAIL_GRID)
    gain_names = ("energy_gain", "max_acceleration", "position_gain", "velocity_gain", "amplitude", "energy_target")
    start = jnp.asarray((0.0, 0.0, np.pi, 0.0), float)

    def run(g: Any, v: Any, k: Any, offset: Any, encoders: bool) -> tuple[Any, Any]:
        def lqr(memory: Any, state: Any) -> tuple[Any, Any]:
            return memory, jnp.clip(-jnp.dot(k, angle_wrapped(state)), -v.constants.force_limit,
                                    v.constants.force_limit)

        level = g[names.index("catch_level")] * catch_value(riccati, params.track_limit, 1.0)
        k_e, a_max, k_x, k_v, amplitude, energy_target = (g[names.index(n)] for n in gain_names)
        law = rail_law(v.constants, lqr, k_e, a_max, k_x, k_v, amplitude, energy_target, jnp.asarray(riccati), level,
                       params.track_limit, dt=params.control_period)
        memory = (jnp.bool_(False), jnp.int32(0))
        states = closed_loop(law, memory, start.at[2].add(offset), jnp.zeros(steps, float), v, None, params,
                             estimate=encoders)
        down = jnp.abs(wrap_angle(states[:, 2])) >= 0.2
        return jnp.max(jnp.abs(states[:, 0])), jnp.max(jnp.where(down, jnp.arange(steps + 1), -1))

    return run


@functools.lru_cache(maxsize=32)  # a design takes seconds; the same rig asks for it again (simulate, maps, validation)
@float64
def design_for_rail(params: PlantParams, margin: float = RAIL_MARGIN, duration: float = 30.0,
                    sampled: bool = False) -> dict:
    """The gains of :data:`RAIL_GRID` under which :class:`RailSwingUp` on ``params`` swings the pole up from hanging
    at rest, holds it within 0.2 rad for the last 2 s of ``duration`` and keeps the cart within ``(1 - margin)`` of
    the rail all the while: of those, the one that does so on the most of :data:`MODEL_VARIANTS`, and of those the
    one up soonest on its worst variant. Every combination runs at once (``vmap``), on the whole rig the model holds
    (actuator, friction, encoders); the catch designed at the rig's control period if ``sampled`` (:class:`LQR`).
    Raises :class:`~invpend.errors.InvalidValue` if none does.
    """
    import itertools

    from invpend.rig.variation import fixed

    names = tuple(RAIL_GRID)
    combos = np.array(list(itertools.product(*RAIL_GRID.values())))
    combos[:, names.index("amplitude")] *= params.track_limit / 0.4
    steps = int(round(duration / params.control_period))
    room = (1 - margin) * params.track_limit
    _, riccati = lqr_solution(params, rail_weights(params), period=_period(params, sampled))
    # one compiled program for every variant: the rig's numbers are its arguments, not its constants
    tries = jax.jit(jax.vmap(_rail_trial(params, riccati, steps), (0, None, None, None, None)), static_argnums=4)
    held, worst = np.zeros(len(combos), int), np.zeros(len(combos))
    for i, factors in enumerate(({}, *MODEL_VARIANTS)):
        model = model_variant(params, factors)
        v = jax.tree_util.tree_map(lambda a: jnp.asarray(a), fixed({}, model))
        k = jnp.asarray(lqr_gain(model, rail_weights(params), period=_period(params, sampled)))
        reach, last_down = (np.asarray(a) for a in tries(jnp.asarray(combos), v, k, factors.get("start", 0.0),
                                                           model.has_encoders))
        ok = (reach <= room) & (last_down < steps - int(round(2.0 / params.control_period)))
        if i == 0:
            nominal = ok
        held += ok
        worst = np.maximum(worst, np.where(ok, last_down, 0))
    if not nominal.any():
        raise InvalidValue(f"no swing-up of the rail-aware design keeps the cart within {room:.2f} m on this rig's "
                           f"model; a longer rail, a stronger actuator or a lighter cart is needed")
    # the most variants held, then the soonest up on the worst of them
    score = np.where(nominal, held * (steps + 1) - worst, -np.inf)
    best = combos[int(np.argmax(score))]
    return {n: float(v) for n, v in zip(names, best, strict=True)}
