"""Evidence that the physics is right: an independent integrator, energy, linearisation, batching."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from invpend.rig.params import COULOMB_SPEED, PlantParams
from invpend.rig.plant import (
    constants,
    derivatives,
    energy,
    linearise,
    rollout_jit,
    stacked_constants,
    step,
    step_jit,
)

pytestmark = pytest.mark.usefixtures("float64")

TOL_DRY = 3e-5
"""With dry friction the smooth sign turns within ~v_c = 1 cm/s each time the cart's speed crosses zero, and
RK4 needs shorter steps there: at 40 substeps the deviation measured 9.1e-6 over these 10 s (at the
default 10 substeps, 3.6e-3)."""


def reference_rhs(params: PlantParams, force: float):
    """The equations of docs/task.md written out again, independently of invpend.rig.plant, for scipy."""
    M, m, l, b, bp, g, fc = (params.cart_mass, params.pole_mass, params.pole_half_length,
                             params.cart_friction, params.pivot_friction, params.gravity, params.coulomb_friction)
    J = params.pole_centroid_inertia

    def rhs(t, s):
        x, xd, th, thd = s
        mass = np.array([[M + m, m * l * math.cos(th)], [m * l * math.cos(th), J + m * l * l]])
        dry = fc * math.tanh(xd / COULOMB_SPEED)
        f = np.array([force - b * xd - dry + m * l * math.sin(th) * thd**2, m * g * l * math.sin(th) - bp * thd])
        xdd, thdd = np.linalg.solve(mass, f)
        return [xd, xdd, thd, thdd]

    return rhs


@pytest.mark.parametrize("inertia,dry,substeps,tolerance",
                         [("rod", 0.0, 10, 1e-7), ("point", 0.0, 10, 1e-7), ("rod", 0.8, 40, TOL_DRY)])
def test_agrees_with_solve_ivp_over_10_s_of_random_forcing(inertia, dry, substeps, tolerance):
    params = PlantParams(pole_inertia=inertia, pivot_friction=0.01, coulomb_friction=dry, substeps=substeps)
    rng = np.random.default_rng(1)
    n = 500  # 10 s of 20 ms steps
    forces = rng.uniform(-params.force_limit, params.force_limit, n)
    dist = rng.normal(0.0, 1.0, n)
    s0 = np.array([0.0, 0.0, math.pi - 0.3, 0.0])
    ours = np.asarray(rollout_jit(s0, forces, dist, constants(params), substeps=params.substeps))
    ref = np.empty((n, 4))
    s = s0
    for k in range(n):
        sol = solve_ivp(reference_rhs(params, forces[k] + dist[k]), (0, 0.02), s, method="DOP853", rtol=1e-12,
                        atol=1e-12)
        s = sol.y[:, -1]
        ref[k] = s
    err = np.max(np.abs(ours - ref))
    assert err < tolerance, f"max deviation from solve_ivp {err:.3g}"
    # the run really exercised the nonlinear range
    assert np.ptp(ours[:, 2]) > 1.0


def test_energy_is_conserved_without_friction_or_force():
    params = PlantParams(cart_friction=0.0, pivot_friction=0.0)
    c = constants(params)
    s0 = jnp.array([0.3, 1.0, 2.0, -3.0])
    states = rollout_jit(s0, jnp.zeros(500), jnp.zeros(500), c, substeps=params.substeps)
    e = np.asarray(jax.vmap(lambda s: energy(s, c))(states))
    e0 = float(energy(s0, c))
    assert np.max(np.abs(e - e0)) < 1e-8 * max(1.0, abs(e0))


def test_friction_dissipates_energy():
    params = PlantParams(pivot_friction=0.01)
    c = constants(params)
    s0 = jnp.array([0.0, 1.0, 2.0, -3.0])
    states = rollout_jit(s0, jnp.zeros(500), jnp.zeros(500), c, substeps=params.substeps)
    e = np.asarray(jax.vmap(lambda s: energy(s, c))(states))
    assert e[-1] < float(energy(s0, c)) - 0.05
    assert np.all(np.diff(e) <= 1e-12)


@pytest.mark.parametrize("inertia", ["rod", "point"])
def test_linearisation_matches_finite_differences(inertia):
    params = PlantParams(pole_inertia=inertia, pivot_friction=0.02)
    a, b = linearise(params)
    c = constants(params)
    f = lambda s, u: np.asarray(derivatives(jnp.asarray(s), u, c))  # noqa: E731
    h = 1e-6
    a_fd = np.column_stack([(f(h * e, 0.0) - f(-h * e, 0.0)) / (2 * h) for e in np.eye(4)])
    b_fd = (f(np.zeros(4), h) - f(np.zeros(4), -h)) / (2 * h)
    np.testing.assert_allclose(a, a_fd, atol=1e-6)
    np.testing.assert_allclose(b[:, 0], b_fd, atol=1e-6)
    assert np.max(np.linalg.eigvals(a).real) > 5.0, "upright is unstable"


def test_point_mass_linearisation_textbook():
    p = PlantParams(pole_inertia="point", cart_friction=0.0)
    a, b = linearise(p)
    M, m, l, g = p.cart_mass, p.pole_mass, p.pole_half_length, p.gravity
    assert a[1, 2] == pytest.approx(-m * g / M)
    assert a[3, 2] == pytest.approx((M + m) * g / (M * l))
    assert b[1, 0] == pytest.approx(1 / M)
    assert b[3, 0] == pytest.approx(-1 / (M * l))


def test_force_is_saturated_but_disturbance_is_not(params):
    c = constants(params)
    s = jnp.zeros(4)
    s_big, applied = step_jit(s, 100.0, 0.0, c, substeps=10)
    s_lim, _ = step_jit(s, params.force_limit, 0.0, c, substeps=10)
    assert float(applied) == params.force_limit
    np.testing.assert_allclose(s_big, s_lim)
    s_d, applied = step_jit(s, 0.0, 100.0, c, substeps=10)
    assert float(applied) == 0.0 and float(s_d[1]) > float(s_lim[1])


def test_sign_conventions(params):
    c = constants(params)
    s, _ = step_jit(jnp.zeros(4), 5.0, 0.0, c, substeps=10)
    assert s[0] > 0 and s[1] > 0, "force > 0 pushes the cart to +x"
    assert s[2] < 0, "accelerating the cart to +x tips the pole's top towards -x"
    s, _ = step_jit(jnp.array([0.0, 0.0, 0.1, 0.0]), 0.0, 0.0, c, substeps=10)
    assert s[2] > 0.1, "theta > 0 falls further towards +x"
    s, _ = step_jit(jnp.array([0.0, 0.0, math.pi, 0.0]), 0.0, 0.0, c, substeps=10)
    np.testing.assert_allclose(s, [0, 0, math.pi, 0], atol=1e-12)


def test_vmap_over_states_and_plants():
    plants = [PlantParams(cart_mass=m) for m in (0.3, 0.46, 1.0)]
    cs = stacked_constants(plants)
    states = jnp.tile(jnp.array([0.0, 0.0, 0.2, 0.0]), (3, 1))
    batched, _ = jax.vmap(lambda s, c: step(s, 3.0, 0.0, c, 10))(states, cs)
    for i, p in enumerate(plants):
        single, _ = step_jit(states[i], 3.0, 0.0, constants(p), substeps=10)
        np.testing.assert_allclose(batched[i], single, atol=1e-14)
    assert len({float(v) for v in batched[:, 1]}) == 3


def test_the_float_plant_is_the_jax_plant():
    """The environment's numba-compiled plant (invpend.rig.scalar) compiles the same equations and RK4 as the
    JAX plant: over random trajectories of both inertia kinds the two agree to 1e-10."""
    from invpend.rig import scalar

    rng = np.random.default_rng(7)
    worst = 0.0
    for k in range(20):
        params = PlantParams(pole_inertia="rod" if k % 2 else "point", pivot_friction=0.01 * (k % 3),
                             pole_mass=rng.uniform(0.1, 0.4), cart_friction=rng.uniform(0, 0.5),
                             coulomb_friction=rng.uniform(0, 1) * (k % 2))
        c_jax, c_float = constants(params), scalar.constants(params)
        s = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi), rng.uniform(-3, 3)])
        forces, dist = rng.uniform(-20, 20, 50), rng.normal(0, 1, 50)  # beyond the force limit too
        ours = np.asarray(rollout_jit(s, forces, dist, c_jax, substeps=params.substeps))
        for t in range(50):
            s, applied = scalar.step(s, forces[t], dist[t], c_float, params.substeps)
            assert applied == np.clip(forces[t], -params.force_limit, params.force_limit)
            worst = max(worst, float(np.max(np.abs(s - ours[t]))))
    assert worst < 1e-10, f"the two plants differ by {worst:.3g}"
