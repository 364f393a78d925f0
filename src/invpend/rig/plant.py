"""Equations of motion of the cart-pole, RK4 integration and linearisation, written once.

State ``s = (x, x_dot, theta, theta_dot)``: x > 0 to the right, theta = 0 upright, theta = pi hanging,
theta > 0 leans the pole's top towards +x. With J_c the pole's inertia about its centroid (``docs/task.md``)::

    (M + m) x'' + m l cos(theta) theta'' - m l sin(theta) theta'^2 = u + d - b x' - F_c tanh(x'/v_c)
    m l cos(theta) x'' + (J_c + m l^2) theta'' - m g l sin(theta) = -b_p theta'

u is the actuator's force (:mod:`invpend.rig.actuator` makes it from the controller's command: dead zone,
saturation to +-force_limit, lag); d is a disturbance force on the cart, not saturated; F_c is dry friction.

Every function is a pure ``jax.numpy`` function of (state, force, disturbance, constants),
so the Gymnasium environment, the compiled training loop and the evaluation share this one code, and
``jax.vmap`` batches it over states or over plants.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from invpend._jax import float64, jax, jit, jnp, namespace
from invpend.rig.params import CONTROL_PERIOD, PlantParams, centroid_inertia, motor_terms

__all__ = ["CONTROL_PERIOD", "PlantConstants", "accelerations", "constants", "derivatives", "energy",
           "force_for_cart_acceleration", "linearise", "rk4", "rollout", "runge_kutta", "saturate", "stacked_constants",
           "step"]


class PlantConstants(NamedTuple):
    """The numbers the equations need, as a pytree of arrays (stack several to vmap over plants): each a float, a
    numpy float64 or a JAX array."""

    cart_mass: Any
    pole_mass: Any
    pole_half_length: Any
    pole_centroid_inertia: Any
    cart_friction: Any
    pivot_friction: Any
    gravity: Any
    force_limit: Any
    coulomb_friction: Any
    coulomb_speed: Any
    actuator_lag: Any
    force_deadband: Any
    x_resolution: Any
    theta_counts: Any


def array_namespace(values: dict) -> tuple[Any, Any]:
    """(jax.numpy, the default float) if any of ``values`` is a JAX value (drawn inside a compiled function),
    else (numpy, float64): the form of the plant's numbers made from them."""
    xp = namespace(*values.values())
    return (jnp, float) if xp is jnp else (np, np.float64)


def constants(params: PlantParams, **values: Any) -> PlantConstants:
    """The plant's constants: numpy float64 scalars, or JAX arrays of the default float type where an
    override is a JAX value. Numpy keeps them float64 until a compiled function takes them, which then
    computes in its own precision (float64 in :func:`invpend._jax.float64_scope`).

    :param values: fields of ``params`` to override, possibly JAX values traced inside a compiled function
        (a plant drawn afresh for each training episode); the pole's inertia follows its mass and length.
    """
    xp, dtype = array_namespace(values)
    # Fields not drawn stay numpy constants, so that a plant term known to be zero is left out of the
    # compiled step (is_static_zero) whether or not other fields are drawn.
    get = {f: xp.asarray(values[f], dtype=dtype) if f in values else np.asarray(getattr(params, f), np.float64)
           for f in PlantConstants._fields if f != "pole_centroid_inertia"}
    inertia = centroid_inertia(params.pole_inertia, get["pole_mass"], get["pole_half_length"])
    motor = {name: values.get(name, getattr(params, name)) for name in MOTOR}
    if not is_static_zero(motor["motor_torque_constant"]):
        # the motor, seen from the cart: its voltage limit as a force limit, its back-EMF as viscous friction
        per_volt, damping = motor_terms(*(motor[name] for name in MOTOR[:4]))
        get["cart_friction"] = xp.asarray(get["cart_friction"] + damping, dtype)
        get["force_limit"] = xp.asarray(xp.minimum(get["force_limit"], per_volt * motor["motor_voltage_limit"]), dtype)
    return PlantConstants(**get, pole_centroid_inertia=xp.asarray(inertia, dtype))


MOTOR = ("motor_torque_constant", "motor_resistance", "motor_gear_ratio", "motor_pinion_radius", "motor_voltage_limit")
"""The DC motor's parameters (:attr:`~invpend.rig.params.PlantParams.motor_torque_constant`): a rig with a motor is a
plant whose cart friction gains the back-EMF's damping and whose force limit is the voltage limit's force, so that
its equations, actuator and every closed loop stay as they are."""


def stacked_constants(params: list[PlantParams]) -> PlantConstants:
    """Constants of several plants stacked along a leading axis, for ``jax.vmap`` over plants."""
    each = [constants(p) for p in params]
    return PlantConstants(*(np.stack(column) for column in zip(*each, strict=False)))


def is_static_zero(value: Any) -> bool:
    """``value`` is zero, and known to be when a function is traced (a constant of the plant, not drawn)."""
    if isinstance(value, float):  # the float plant's constants, checked at every step: no array round trip
        return value == 0.0
    if isinstance(value, (np.ndarray, np.generic)):  # known without JAX, which a numpy caller need not import
        return bool(np.all(value == 0))
    return not isinstance(value, jax.core.Tracer) and bool(np.all(np.asarray(value) == 0))


def _staged(c: PlantConstants) -> PlantConstants:
    # As JAX values, so that arithmetic between constants is compiled with the rest of the step rather than
    # done by numpy at trace time: XLA rounds it the same way whether the constants are drawn or fixed.
    return PlantConstants(*(jnp.asarray(v) for v in c))


def saturate(force: Any, c: PlantConstants) -> Any:
    return jnp.clip(force, -c.force_limit, c.force_limit)


def accelerations(x_dot: Any, sin: Any, cos: Any, theta_dot: Any, force: Any, c: PlantConstants) -> tuple[Any, Any]:
    """(x'', theta'') for total cart force ``force`` (dry friction included) at an angle given by its sine
    and cosine.

    Plain arithmetic on its arguments, the one home of the equations: :func:`derivatives` calls it on JAX
    values, and :mod:`invpend.rig.scalar` compiles this same function with numba for one plant in floats.
    """
    m, l = c.pole_mass, c.pole_half_length
    # The 2x2 mass matrix is solved in closed form: its determinant is
    # m l^2 (M + m sin^2) + J_c (M + m) > 0 for any angle, so no pivoting is needed.
    a11 = c.cart_mass + m
    a12 = m * l * cos
    a22 = c.pole_centroid_inertia + m * l * l
    rhs1 = force - c.cart_friction * x_dot + m * l * sin * theta_dot**2
    rhs2 = m * c.gravity * l * sin - c.pivot_friction * theta_dot
    det = a11 * a22 - a12 * a12
    return (a22 * rhs1 - a12 * rhs2) / det, (a11 * rhs2 - a12 * rhs1) / det


def derivatives(state: Any, force: Any, c: PlantConstants) -> Any:
    """ds/dt for total cart force ``force`` (controller plus disturbance, already saturated): in numpy where the
    state, the force and the constants are numpy values or numbers (a controller's law stepped from Python, the
    linearisation), else in JAX."""
    x_dot, theta, theta_dot = state[1], state[2], state[3]
    # Dry friction only where a plant may have it: its term (zero when F_c = 0) would still change how XLA
    # contracts the equations' products into fused multiply-adds, and with it the last bits of every run.
    dry = not is_static_zero(c.coulomb_friction)
    xp = namespace(state, force, *c)
    if xp is jnp:
        c = _staged(c)
    if dry:
        force = force - c.coulomb_friction * xp.tanh(x_dot / c.coulomb_speed)
    x_ddot, theta_ddot = accelerations(x_dot, xp.sin(theta), xp.cos(theta), theta_dot, force, c)
    return xp.stack([x_dot, x_ddot, theta_dot, theta_ddot])


def runge_kutta(derivatives_of: Callable[[Any, Any, Any], Any]) -> Callable[[Any, Any, Any, Any], Any]:
    """``rk4(s, total, c, h)``: one classical Runge-Kutta step of length ``h`` of ds/dt = ``derivatives_of(s, total,
    c)``. Arithmetic on arrays over the derivatives it is given: :data:`rk4` is it over :func:`derivatives`, and
    :mod:`invpend.rig.scalar` compiles it with numba over its float derivatives, so RK4 is written once."""

    def rk4(s: Any, total: Any, c: Any, h: Any) -> Any:
        k1 = derivatives_of(s, total, c)
        k2 = derivatives_of(s + 0.5 * h * k1, total, c)
        k3 = derivatives_of(s + 0.5 * h * k2, total, c)
        k4 = derivatives_of(s + h * k3, total, c)
        return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    return rk4


rk4 = runge_kutta(derivatives)
"""One RK4 step of :func:`derivatives`: ``rk4(s, total, c, h)``."""


def step(state: Any, force: Any, disturbance: Any, c: PlantConstants, substeps: int = 10,
         dt: float = CONTROL_PERIOD) -> tuple[Any, Any]:
    """Advance one control period: saturate ``force``, hold it and ``disturbance``, RK4 over substeps.

    :param state: (x, x_dot, theta, theta_dot)
    :param force: the controller's force in N, saturated here to +-force_limit
    :param disturbance: force on the cart in N, held over the period, not saturated
    :param c: the plant's constants (:func:`constants`)
    :param substeps: RK4 substeps per period (static)
    :param dt: the control period in s
    :return: (next state, the applied force after saturation)
    """
    applied = saturate(force, c)
    total = applied + disturbance
    h = dt / substeps

    def substep(s: Any, _: Any) -> Any:
        return rk4(s, total, c, h), None

    state, _ = jax.lax.scan(substep, jnp.asarray(state, dtype=float), None, length=substeps)
    return state, applied


def step_in_numpy(state: Any, force: Any, disturbance: Any, c: PlantConstants, substeps: int = 10,
                  dt: float = CONTROL_PERIOD) -> tuple[Any, Any]:
    """:func:`step` in numpy, over any batch of plants (``state`` (4, ...), the constants numpy values): for a few
    periods stepped from Python, where compiling the step would cost more than its arithmetic."""
    applied = np.clip(force, -c.force_limit, c.force_limit)
    total = applied + disturbance
    for _ in range(substeps):
        state = rk4(state, total, c, dt / substeps)
    return state, applied


def rollout(state: Any, forces: Any, disturbances: Any, c: PlantConstants, substeps: int = 10,
            dt: float = CONTROL_PERIOD) -> Any:
    """Open-loop trajectory: the states after each of ``forces`` (shape (T,)), as an array (T, 4)."""

    def one(s: Any, fd: Any) -> Any:
        s, _ = step(s, fd[0], fd[1], c, substeps, dt)
        return s, s

    _, states = jax.lax.scan(one, jnp.asarray(state, dtype=float), jnp.stack([forces, disturbances], axis=1))
    return states


def force_for_cart_acceleration(state: Any, x_ddot: Any, c: PlantConstants) -> Any:
    """The cart force that gives the cart acceleration ``x_ddot`` at ``state``.

    The cart's acceleration is affine in the force, so two evaluations of :func:`derivatives` give it
    exactly (up to rounding) without a second copy of the equations.
    """
    free = derivatives(state, 0.0, c)[1]
    per_newton = derivatives(state, 1.0, c)[1] - free
    return (x_ddot - free) / per_newton


def energy(state: Any, c: PlantConstants) -> Any:
    """Total mechanical energy in J, potential zero at the hinge height (conserved without friction and force)."""
    x_dot, theta, theta_dot = state[1], state[2], state[3]
    c = _staged(c)
    m, l = c.pole_mass, c.pole_half_length
    kinetic = (
        0.5 * (c.cart_mass + m) * x_dot**2
        + m * l * jnp.cos(theta) * x_dot * theta_dot
        + 0.5 * (c.pole_centroid_inertia + m * l * l) * theta_dot**2
    )
    return kinetic + m * c.gravity * l * jnp.cos(theta)


COMPLEX_STEP = 2.0**-600
"""The step of :func:`linearise`'s complex-step derivatives: small enough that its square vanishes beside any
term, a power of two so that dividing by it is exact."""


def linearise(params: PlantParams, state: Any = (0.0, 0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of ds/dt = A s + B u about ``state`` with u = 0 (default: upright at rest).

    The derivatives of :func:`derivatives` by complex step, ``Im f(s + i h e_j) / h`` (Squire and Trapp, "Using
    complex variables to estimate derivatives of real functions", SIAM Review 40, 1998): exact to rounding like
    automatic differentiation, as the equations are arithmetic and analytic functions, and in numpy, so that an
    LQR design needs no JAX.
    """
    # Dry friction has no linearisation at rest: the slope of its smooth sign, F_c/v_c, is an artefact of
    # the smoothing, and would show up in A as a large viscous friction.
    c = constants(params)._replace(coulomb_friction=np.float64(0.0))
    s0, h = np.asarray(state, dtype=np.complex128), COMPLEX_STEP
    a = np.column_stack([derivatives(s0 + 1j * h * e, 0.0, c).imag / h for e in np.eye(4)])
    b = derivatives(s0, 1j * h, c).imag / h
    return a, b.reshape(4, 1)


# Compiled forms for eager callers, in float64 whatever the caller's JAX setting.
step_jit = float64(jit(step, static_argnames=("substeps",)))
rollout_jit = float64(jit(rollout, static_argnames=("substeps",)))
