"""Domain randomisation: plants drawn inside the compiled episode, within their ranges, reproducibly; the
delay line and the sensor. That a randomised agent learns is tested with the report's randomised agent
(``test_past_commands.py``; why not this one: ``learning_setups.py``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.envs.task import TaskConfig
from invpend.rig.params import PlantParams
from invpend.rig.step import MAX_DELAY, delay_line
from invpend.rig.variation import draw, fixed, parse_range
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry, make_episode_fn

pytestmark = pytest.mark.usefixtures("float64")

RANGES = ("pole_mass=0.5x:2x", "cart_friction=0:6x", "obs_noise=0:0.02", "action_delay=0:2")


def test_draws_stay_in_their_ranges_and_differ_by_key():
    nominal = PlantParams()
    ranges = tuple(parse_range(r, nominal) for r in RANGES)
    draws = [draw(ranges, jax.random.PRNGKey(k), nominal) for k in range(200)]
    mass = np.array([float(v.constants.pole_mass) for v in draws])
    friction = np.array([float(v.constants.cart_friction) for v in draws])
    lags = [float(draw((parse_range("actuator_lag=0.01:0.05"),), jax.random.PRNGKey(k)).constants.actuator_lag)
            for k in range(20)]
    assert 0.01 <= min(lags) and max(lags) <= 0.05 and np.ptp(lags) > 0.02
    noise = np.array([float(v.obs_noise) for v in draws])
    delay = np.array([int(v.delay) for v in draws])
    assert 0.1 <= mass.min() and mass.max() <= 0.4 and np.ptp(mass) > 0.2
    assert 0.0 <= friction.min() and friction.max() <= 0.48
    assert 0.0 <= noise.min() and noise.max() <= 0.02
    assert set(delay) == {0, 1, 2}
    # the pole's inertia follows its drawn mass, as PlantParams computes it
    v = draws[0]
    assert float(v.constants.pole_centroid_inertia) == pytest.approx(
        nominal.replace(pole_mass=float(v.constants.pole_mass)).pole_centroid_inertia)
    # untouched parameters stay nominal
    assert all(float(d.constants.cart_mass) == nominal.cart_mass for d in draws)


def test_the_delay_line_hands_on_the_command_of_delay_steps_ago():
    v = fixed({"action_delay": 2})
    pending, acting = jnp.zeros(MAX_DELAY + 1), []
    for u in (1.0, 2.0, 3.0, 4.0):
        pending, now = delay_line(pending, jnp.float64(u), v)
        acting.append(float(now))
    assert acting == [0.0, 0.0, 1.0, 2.0]


SMALL = TrainConfig(agent_config=AgentConfig.for_agent(
    "improved-ddpg", replay_capacity=20000, pool_capacity=2000), task=TaskConfig(duration=4), seed=5)


def _episodes(cfg, n=3, drawn=True):
    fn = jax.jit(make_episode_fn(cfg))
    carry, out = init_carry(cfg), []
    for _ in range(n):
        carry, stats = fn(carry, drawn)
        out.append((float(stats.reward), int(stats.length)))
    return out


@pytest.mark.slow
def test_randomised_training_is_reproducible_and_differs_from_nominal():
    randomised = SMALL.replace(randomize=RANGES)
    a, b = _episodes(randomised), _episodes(randomised)
    assert a == b
    assert a != _episodes(SMALL)
    # the drawn plant is the one simulated: a far heavier, draggier plant changes the episodes
    heavy = SMALL.replace(randomize=("cart_mass=3x:3.01x", "cart_friction=20x:20.1x"))
    assert _episodes(heavy) != _episodes(SMALL.replace(randomize=("cart_mass=1x:1.0001x",)))


@pytest.mark.slow
def test_the_effects_of_real_rigs_are_drawn_and_act_in_training():
    """Drawn inside the compiled episode (traced, unlike a fixed plant's): a lagged, dead-zoned actuator and dry
    friction change the episodes, and a range at zero gives the nominal ones."""
    rig = ("actuator_lag=0.03:0.05", "force_deadband=1:2", "coulomb_friction=0.5:1")
    nominal = _episodes(SMALL)
    rigged = _episodes(SMALL.replace(randomize=rig))
    assert rigged != nominal and all(np.isfinite(r) for r, _ in rigged)
    near_zero = ("actuator_lag=0:1e-12", "force_deadband=0:1e-12", "coulomb_friction=0:1e-12")
    np.testing.assert_allclose(_episodes(SMALL.replace(randomize=near_zero)), nominal, rtol=1e-6)


@pytest.mark.slow
def test_the_curriculum_trains_on_the_nominal_plant_until_the_plants_are_drawn():
    """With ``randomize_from = "success"`` an episode not yet on drawn plants runs on the nominal plant, whatever
    the ranges; once drawn, the episodes are those of a run randomised from the start."""
    heavy = SMALL.replace(randomize=("cart_mass=3x:3.01x", "cart_friction=20x:20.1x"), randomize_from="success")
    light = heavy.replace(randomize=("pole_mass=0.5x:0.51x",))
    before, after = _episodes(heavy, drawn=False), _episodes(heavy, drawn=True)
    assert before == _episodes(light, drawn=False)
    assert before != after
    assert after == _episodes(heavy.replace(randomize_from="start"))


def test_randomize_round_trips_through_the_config(tmp_path):
    import tomllib

    from invpend.runs.config_file import from_dict, to_toml

    cfg = SMALL.replace(randomize=RANGES)
    assert from_dict(tomllib.loads(to_toml(cfg))) == cfg
    assert 'randomize = [' in to_toml(cfg)
