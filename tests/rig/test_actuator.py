"""The effects of real rigs between command and cart: the actuator's dead zone and lag, and dry friction."""

import math

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import invpend
from invpend.rig import scalar
from invpend.rig.actuator import actuate
from invpend.rig.params import CONTROL_PERIOD, COULOMB_SPEED, PlantParams
from invpend.rig.plant import constants, step_jit
from invpend.rig.variation import fixed

pytestmark = pytest.mark.usefixtures("float64")


def test_without_effects_the_force_is_the_saturated_command_bit_for_bit():
    rng = np.random.default_rng(0)
    c_jax, c_float = constants(PlantParams()), scalar.constants(PlantParams())
    for command in np.concatenate([rng.uniform(-30, 30, 50), [0.0, -0.0, 15.0, -15.0, 1e-300]]):
        motor = rng.uniform(-15, 15)
        expected = float(np.clip(command, -15.0, 15.0))
        assert scalar.actuate(motor, command, c_float)[1] == expected
        assert float(jax.jit(actuate)(motor, command, c_jax)[1]) == expected


def test_the_dead_zone_is_simulinks():
    c = scalar.constants(PlantParams(force_deadband=2.0))
    forces = [scalar.actuate(0.0, u, c)[1] for u in (-20.0, -5.0, -2.0, -1.0, 0.0, 1.5, 2.0, 3.0, 16.0)]
    # zero inside the band, the command less the band beyond it, then saturated to +-15 N
    np.testing.assert_allclose(forces, [-15.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 14.0])


@pytest.mark.parametrize("tau", [0.005, 0.03, 0.2])
def test_the_lag_is_a_first_order_response_with_exact_impulse(tau):
    """A step command: the actuator's force at each period's end is u (1 - e^(-t/tau)), and the sum of the
    periods' mean forces times T is the exact impulse, u (t - tau (1 - e^(-t/tau)))."""
    c = scalar.constants(PlantParams(actuator_lag=tau))
    u, motor, impulse = 10.0, 0.0, 0.0
    for k in range(1, 51):
        motor, mean = scalar.actuate(motor, u, c)
        impulse += mean * CONTROL_PERIOD
        t = k * CONTROL_PERIOD
        assert motor == pytest.approx(u * (1 - math.exp(-t / tau)), rel=1e-12, abs=1e-12)
        assert impulse == pytest.approx(u * (t - tau * (1 - math.exp(-t / tau))), rel=1e-10)
        assert 0.0 <= mean <= u


def test_the_compiled_and_the_jax_actuator_agree():
    rng = np.random.default_rng(3)
    step = jax.jit(actuate)
    for _ in range(30):
        params = PlantParams(actuator_lag=rng.uniform(0, 0.06), force_deadband=rng.uniform(0, 3))
        motor, command = rng.uniform(-15, 15), rng.uniform(-25, 25)
        ours = scalar.actuate(motor, command, scalar.constants(params))
        np.testing.assert_allclose(ours, [float(v) for v in step(motor, command, constants(params))], rtol=1e-14,
                                   atol=1e-14)


def test_a_lagged_push_moves_the_cart_as_its_impulse_says():
    """Through the plant: a light pole, no viscous friction, a step command through a 40 ms lag. The cart's
    speed after each period is the impulse over the total mass, as the lag's closed form gives it."""
    params = PlantParams(actuator_lag=0.04, pole_mass=1e-9, cart_friction=0.0)
    c, cf = constants(params), scalar.constants(params)
    s, motor, u = np.array([0.0, 0.0, math.pi, 0.0]), 0.0, 6.0
    for k in range(1, 26):
        motor, force = scalar.actuate(motor, u, cf)
        s, _ = step_jit(s, force, 0.0, c, substeps=10)
        t = k * CONTROL_PERIOD
        expected = u * (t - 0.04 * (1 - math.exp(-t / 0.04))) / (params.cart_mass + params.pole_mass)
        assert float(s[1]) == pytest.approx(expected, rel=1e-6)


def test_dry_friction_stops_a_sliding_cart_where_its_work_says():
    """A cart sliding at 0.5 m/s with only dry friction (1 N) stops after v^2 M / (2 F_c) and stays stopped."""
    params = PlantParams(coulomb_friction=1.0, cart_friction=0.0, pole_mass=1e-9)
    s, c = np.array([0.0, 0.5, math.pi, 0.0]), scalar.constants(params)
    for _ in range(50):
        s, _ = scalar.step(s, 0.0, 0.0, c, params.substeps)
    mass = params.cart_mass + params.pole_mass
    assert s[0] == pytest.approx(0.5**2 * mass / 2.0, rel=0.02)
    assert abs(s[1]) < COULOMB_SPEED / 10


def test_the_environment_applies_the_actuator():
    lagged = gym.make(invpend.ENV_ID, params=PlantParams(actuator_lag=0.05))
    lagged.reset(seed=0)
    _, _, _, _, info = lagged.step(np.array([1.0], np.float32))
    assert info["force"] == pytest.approx(15.0 * (1 - 0.05 / 0.02 * (1 - math.exp(-0.4))))
    banded = gym.make(invpend.ENV_ID, params=PlantParams(force_deadband=3.0), initial="hanging")
    banded.reset(seed=0)
    start = banded.unwrapped.state.copy()
    for _ in range(20):
        _, _, _, _, info = banded.step(np.array([0.19], np.float32))  # 2.85 N: inside the 3 N band
        assert info["force"] == 0.0
    # at rest but for sin(pi)'s rounding: 2.85 N against the cart would have moved it by centimetres
    np.testing.assert_allclose(banded.unwrapped.state, start, atol=1e-12)


def test_the_vector_and_functional_environments_apply_the_actuator():
    params = PlantParams(actuator_lag=0.03, force_deadband=1.0, coulomb_friction=0.5)
    single = gym.make(invpend.ENV_ID, params=params)
    vector = gym.make_vec(invpend.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", params=params)
    single.reset(seed=0)
    vector.reset(seed=0)
    single.unwrapped.state = vector.unwrapped.state[0].copy()
    actions = np.random.default_rng(1).uniform(-1, 1, (40, 1)).astype(np.float32)
    for a in actions:
        obs, _, _, _, info = single.step(a)
        obs_v, _, _, _, info_v = vector.step(np.stack([a, a]))
        assert info_v["force"][0] == pytest.approx(info["force"], abs=1e-9)
        np.testing.assert_allclose(obs_v[0], obs, atol=1e-5)
    pytest.importorskip("gymnax")
    from invpend.envs.gymnax_env import CartPoleSwingUp, EnvParams

    env = CartPoleSwingUp(initial="hanging", initial_noise=0.0)
    fparams = EnvParams(rig=fixed({}, params))
    _, state = env.reset(jax.random.PRNGKey(0), fparams)
    _, state, _, _, _, info = env.step(jax.random.PRNGKey(1), state, jnp.array([1.0]), fparams)
    assert float(info["force"]) == pytest.approx(14.0 * (1 - 0.03 / 0.02 * (1 - math.exp(-0.02 / 0.03))))
