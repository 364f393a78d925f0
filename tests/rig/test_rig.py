"""The rig's step (invpend.rig.step): one closed loop for every caller, in JAX and in floats alike."""

import math

import jax
import numpy as np
import pytest

from invpend.envs.gym_env import CartPoleSwingUpEnv
from invpend.rig import scalar
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.scalar import float_rig
from invpend.rig.variation import fixed

EVERY_EFFECT = PlantParams(actuator_lag=0.03, force_deadband=0.4, coulomb_friction=0.5, pivot_friction=0.003,
                           x_resolution=5e-5, theta_counts=2048, motor_torque_constant=7.68e-3, motor_voltage_limit=6.0)
IP02 = dict(motor_torque_constant=7.68e-3, motor_resistance=2.6, motor_gear_ratio=3.71, motor_pinion_radius=6.35e-3)
"""Quanser's IP02 cart: its motor's torque constant, armature resistance, gear ratio and pinion radius."""


def _jax_rig(plant, noise, delay):
    params = fixed({"obs_noise": noise, "action_delay": delay}, plant)
    wiring = rig.Wiring(substeps=plant.substeps, delayed=True, estimate=plant.has_encoders)
    advance = jax.jit(lambda state, u, d, e: rig.advance(state, u, params, wiring, d, e))
    return params, wiring, advance


@pytest.mark.twin
@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_float_rig_is_the_jax_rig_with_every_effect_on(seed):
    """Random commands and disturbances over 300 periods, with lag, dead zone, dry and hinge friction, encoders,
    sensor noise and a delay of two periods: the numba and numpy rig of the Gymnasium environment and the JAX rig
    of the compiled loops give the same states, readings and forces to 1e-10."""
    rng = np.random.default_rng(seed)
    float_params, float_wiring = float_rig(EVERY_EFFECT, obs_noise=0.01, action_delay=2)
    params, wiring, advance = _jax_rig(EVERY_EFFECT, 0.01, 2)
    start = np.array([0.1, 0.0, math.pi - 0.2, 0.0])
    noise = 0.01 * rng.standard_normal((301, 4))
    a, reading_a = rig.reset(None, start, float_params, float_wiring, noise[0], scalar.FLOAT)
    b, reading_b = rig.reset(None, start, params, wiring, noise[0])
    for k in range(300):
        u, d = rng.uniform(-15, 15), rng.normal(0, 0.5)
        a, reading_a = rig.advance(a, u, float_params, float_wiring, d, noise[k + 1], scalar.FLOAT)
        b, reading_b = advance(b, u, d, noise[k + 1])
        np.testing.assert_allclose(a.plant, np.asarray(b.plant), rtol=0, atol=1e-10)
        np.testing.assert_allclose(reading_a, np.asarray(reading_b), rtol=0, atol=1e-10)
        assert abs(a.applied - float(b.applied)) < 1e-10 and abs(a.motor - float(b.motor)) < 1e-10


def test_the_delay_line_and_the_encoders_reach_the_gymnasium_environment():
    """The command acts two steps late, and the observed velocity is the encoders' estimate (zero at the start)."""
    env = CartPoleSwingUpEnv(params=PlantParams(theta_counts=1024), action_delay=2)
    obs, _ = env.reset(seed=0)
    assert obs[2] == 0.0
    forces = [env.step(np.array([1.0], np.float32))[4]["force"] for _ in range(3)]
    assert forces[:2] == [0.0, 0.0] and forces[2] == pytest.approx(15.0)
    quantum = 2 * math.pi / 1024
    theta = math.atan2(obs[0], obs[1])
    assert abs(theta / quantum - round(theta / quantum)) < 1e-4


@pytest.mark.parametrize("bad", [{"obs_noise": -0.1}, {"obs_noise": math.nan}, {"action_delay": 4},
                                 {"action_delay": 1.5}])
def test_the_environment_refuses_an_impossible_rig(bad):
    from invpend.errors import InvalidValue

    with pytest.raises(InvalidValue):
        CartPoleSwingUpEnv(**bad)


def test_a_batch_of_rigs_is_one_vmap_of_the_step():
    plants = [fixed({"pole_mass": m}) for m in (0.1, 0.2, 0.4)]
    params = rig.stack(plants)
    wiring = rig.Wiring()
    starts = np.tile([0.0, 0.0, math.pi - 0.1, 0.0], (3, 1))

    def run(p, s):
        state, _ = rig.reset(None, s, p, wiring)
        state, _ = rig.step(None, state, 5.0, p, wiring)
        return state.plant

    batched = np.asarray(jax.vmap(run)(params, starts))
    each = np.stack([np.asarray(run(p, s)) for p, s in zip(plants, starts, strict=True)])
    np.testing.assert_allclose(batched, each, atol=1e-6)
    assert len({round(float(v), 6) for v in batched[:, 3]}) == 3


def test_a_rig_without_a_motor_computes_as_before_whatever_its_motor_parameters():
    from invpend.rig.plant import constants

    plain, unused = constants(PlantParams()), constants(PlantParams(motor_resistance=9.0, motor_voltage_limit=1.0))
    assert all(np.asarray(a).tobytes() == np.asarray(b).tobytes() for a, b in zip(plain, unused, strict=True))


@pytest.mark.usefixtures("float64")
def test_the_motors_back_emf_brings_the_cart_to_its_terminal_speed():
    """A constant command on the IP02's motor: the amplifier's voltage is the command over the motor's force per
    volt, and the cart settles where the force k_f V equals the damping of friction and back-EMF,
    v = command / (b + K_g^2 K_t^2 / (R_m r^2)), about 0.38 m/s for 3 N, where without the motor it would
    accelerate to 37.5 m/s."""
    from invpend.rig.params import motor_terms

    plant = PlantParams(**IP02, pivot_friction=0.05, track_limit=1e3)
    params, wiring, advance = _jax_rig(plant, 0.0, 0)
    state, _ = rig.reset(None, [0.0, 0.0, math.pi, 0.0], params, wiring)
    for _ in range(500):
        state, _ = advance(state, 3.0, 0.0, None)
    _, back_emf = motor_terms(*IP02.values())
    assert float(state.plant[1]) == pytest.approx(3.0 / (plant.cart_friction + back_emf), rel=1e-3)


def test_the_amplifiers_voltage_limit_caps_the_force():
    from invpend.rig.params import motor_terms

    plant = PlantParams(**IP02, motor_voltage_limit=3.0)
    per_volt, _ = motor_terms(*IP02.values())
    env = CartPoleSwingUpEnv(params=plant)
    env.reset(seed=0)
    force = env.step(np.array([1.0], np.float32))[4]["force"]
    assert force == pytest.approx(3.0 * per_volt) and force < plant.force_limit


def test_a_motor_is_a_rig_parameter_like_any_other():
    """Drawn inside a compiled function, set on the command line, refused where impossible."""
    from invpend.errors import ParameterError
    from invpend.rig.variation import draw, parse_range

    drawn = draw((parse_range("motor_torque_constant=5e-3:1e-2"),), jax.random.PRNGKey(0))
    assert 0.08 < float(drawn.constants.cart_friction) < 15.0
    assert PlantParams().with_assignments(["motor_torque_constant=7.68e-3"]).has_motor
    with pytest.raises(ParameterError, match="motor_resistance must be positive"):
        PlantParams(motor_resistance=0.0)
