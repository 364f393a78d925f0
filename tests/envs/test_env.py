import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import invpend
from invpend.envs.gym_env import CartPoleSwingUpEnv
from invpend.rig.disturbances import Pulse, WhiteNoise
from invpend.rig.params import PlantParams


def test_registered_on_import():
    env = gym.make(invpend.ENV_ID)
    assert isinstance(env.unwrapped, CartPoleSwingUpEnv)


def test_the_spec_gives_the_horizon_and_gym_make_can_shorten_or_lengthen_it():
    from invpend.envs.task import TaskConfig

    assert gym.make(invpend.ENV_ID).spec.max_episode_steps is None  # the env's own: the task's at the rig's period

    def steps(env):
        env.reset(seed=0)
        n = 0
        while True:
            n += 1
            _, _, terminated, truncated, _ = env.step([0.0])
            if terminated or truncated:
                return n

    assert steps(gym.make(invpend.ENV_ID)) == 1250
    assert steps(gym.make(invpend.ENV_ID, max_episode_steps=30)) == 30
    assert steps(gym.make(invpend.ENV_ID, task=TaskConfig(duration=28), max_episode_steps=1400)) == 1400
    assert steps(gym.make(invpend.ENV_ID, task=TaskConfig(duration=2))) == 100


def test_an_episode_lasts_the_tasks_duration_at_the_rigs_period_and_a_horizon_that_disagrees_is_refused():
    import pytest

    from invpend.envs.task import TaskConfig
    from invpend.errors import InvalidValue
    from invpend.rig.params import PlantParams

    env = gym.make(invpend.ENV_ID, params=PlantParams(control_period=0.005), task=TaskConfig(duration=1.5))
    env.reset(seed=0)
    n = 1
    while not any(env.step([0.0])[2:4]):
        n += 1
    assert n == 300  # 1.5 s at 5 ms, not the 20 ms rig's 75 or the default task's 1250
    with pytest.raises(InvalidValue, match="max_episode_steps=2000 .* disagree"):
        CartPoleSwingUpEnv(task=TaskConfig(duration=30), max_episode_steps=2000)
    with pytest.raises(InvalidValue, match="gym.make's"):
        gym.make(invpend.ENV_ID, task=TaskConfig(duration=30), max_episode_steps=2000).reset(seed=0)


def test_making_and_stepping_the_env_imports_no_jax():
    """The single environment steps on numba: a user of another RL library does not pay for importing JAX."""
    from fresh_process import loads_jax

    assert not loads_jax("import gymnasium as gym, invpend\n"
                         "env = gym.make(invpend.ENV_ID, render_mode='rgb_array', obs_noise=0.01, action_delay=1)\n"
                         "env.reset(seed=0)\n"
                         "for _ in range(20): env.step(env.action_space.sample())\n"
                         "env.render()")


def test_passes_check_env_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(invpend.ENV_ID, render_mode="rgb_array").unwrapped, skip_render_check=False)


def test_spaces_and_start():
    env = CartPoleSwingUpEnv()
    assert env.action_space.shape == (1,) and env.action_space.low[0] == -1 and env.action_space.high[0] == 1
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs, [0.0, -1.0, 0.0, 0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(info["state"], [0, 0, math.pi, 0])


def test_deterministic_under_seed():
    def run(seed):
        env = CartPoleSwingUpEnv(initial="random-hanging", disturbance=WhiteNoise(seed=None))
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(50):
            obs, r, *_ = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
        return np.concatenate(out)

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_action_scaling_and_reward_uses_applied_force():
    env = CartPoleSwingUpEnv(initial="upright")
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([2.0], dtype=np.float32))
    assert info["force"] == 15.0
    theta = info["state"][2]
    x = info["state"][0]
    assert r == pytest.approx(-0.1 * (5 * theta**2 + x**2 + 0.05 * 15.0**2))


def test_truncation_and_termination():
    env = CartPoleSwingUpEnv(max_episode_steps=20)
    env.reset(seed=0)
    for k in range(20):
        _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated
        assert truncated == (k == 19)
    env = CartPoleSwingUpEnv()
    env.reset(seed=0)
    for _ in range(1250):
        _, r, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated and abs(info["state"][0]) > 3.5
    assert r < -100


def test_constructor_arguments():
    env = CartPoleSwingUpEnv(params=PlantParams(cart_mass=1.0), disturbance=Pulse(delay=0.0), initial="upright")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
    assert info["disturbance"] == 1.0 and info["state"][0] > 0
    with pytest.raises(ValueError):
        CartPoleSwingUpEnv(initial="sideways")


def test_render_draws_cart_and_pole():
    env = CartPoleSwingUpEnv(render_mode="rgb_array", initial="upright")
    env.reset(seed=0)
    up = env.render()
    assert up.shape == (300, 600, 3) and up.dtype == np.uint8
    env.state = np.array([1.0, 0.0, math.pi, 0.0])
    down = env.render()
    assert (up != 255).any() and not np.array_equal(up, down)
    assert CartPoleSwingUpEnv().render() is None
