import math

import numpy as np
import pytest

from invpend.envs.task import TaskConfig, initial_state, observation, out_of_track, reward, wrap_angle

pytestmark = pytest.mark.usefixtures("float64")


def test_wrap_angle_range():
    th = np.array([0.0, math.pi, -math.pi, 3 * math.pi, 2 * math.pi + 0.1, -0.1])
    np.testing.assert_allclose(wrap_angle(th), [0.0, math.pi, math.pi, math.pi, 0.1, -0.1], atol=1e-12)


def test_observation_layout():
    o = np.asarray(observation(np.array([1.0, 2.0, math.pi / 2, 3.0])))
    np.testing.assert_allclose(o, [1.0, 0.0, 3.0, 1.0, 2.0], atol=1e-6)
    assert o.dtype == np.float32


def test_reward_eq_20():
    task = TaskConfig()
    s = np.array([0.5, 0.0, 2 * math.pi + 0.2, 0.0])
    expected = -0.1 * (5 * 0.2**2 + 0.5**2 + 0.05 * 3.0**2)
    assert float(reward(s, 3.0, task)) == pytest.approx(expected)
    hanging = float(reward(np.array([0.0, 0.0, math.pi, 0.0]), 0.0, task))
    assert hanging == pytest.approx(-0.5 * math.pi**2)
    assert 1250 * hanging == pytest.approx(-6168.5, abs=1)  # docs/task.md: about -6,170 for never swinging up
    off = np.array([3.6, 0.0, 0.0, 0.0])
    assert bool(out_of_track(off))
    assert float(reward(off, 0.0, task)) == pytest.approx(-0.1 * 3.6**2 - 100)


def test_initial_states(rng):
    np.testing.assert_allclose(initial_state("hanging"), [0, 0, math.pi, 0])
    np.testing.assert_allclose(initial_state("upright"), [0, 0, 0, 0])
    s = initial_state("random-upright", rng, 0.05)
    assert np.all(np.abs(s) <= 0.05) and np.any(s != 0)
    with pytest.raises(ValueError):
        initial_state("sideways")


def test_initial_state_from_a_jax_key_matches_its_kind():
    import jax

    key = jax.random.PRNGKey(0)
    s = np.asarray(jax.jit(lambda k: initial_state("random-hanging", k, 0.05))(key))
    assert np.all(np.abs(s - [0, 0, math.pi, 0]) <= 0.05) and np.any(s != [0, 0, math.pi, 0])
    anywhere = np.asarray(initial_state("anywhere", key))
    assert anywhere[[0, 1, 3]].tolist() == [0, 0, 0] and -math.pi <= anywhere[2] <= math.pi
    assert -math.pi <= initial_state("anywhere", np.random.default_rng(1))[2] <= math.pi


def test_balance_start_and_success_agree_on_numpy_and_jax():
    import jax.numpy as jnp

    from invpend.envs.task import balance_start, behavioural_success

    theta = np.array([3.0, 1.0, 0.3, 0.1, -0.1, 0.05])
    assert int(balance_start(theta)) == int(balance_start(jnp.asarray(theta))) == 3
    assert int(balance_start(np.array([0.1, 0.5]))) == 2  # ends outside: no balance phase
    states = np.zeros((300, 4))
    states[:100, 2] = math.pi  # hanging for 2 s, then upright to the end
    assert bool(behavioural_success(states)) and bool(behavioural_success(jnp.asarray(states)))
    states[:260, 2] = math.pi  # upright only after 5.2 s: too late
    assert not bool(behavioural_success(states))
    states[:, 2] = 0.0
    states[10, 0] = 3.6  # off the track once
    assert not bool(behavioural_success(states))
