"""The native vector environment: gym.make_vec gives it, each copy behaves as the single environment, the
next-step autoreset of Gymnasium, one plant per copy, and bad arguments refused."""

import gymnasium as gym
import numpy as np
import pytest

import invpend
from invpend.envs.gym_env import CartPoleSwingUpEnv
from invpend.envs.vector_env import CartPoleSwingUpVectorEnv
from invpend.errors import InvalidValue
from invpend.rig.disturbances import WhiteNoise
from invpend.rig.params import PlantParams


def test_make_vec_gives_the_native_vector_environment():
    envs = gym.make_vec(invpend.ENV_ID, num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, CartPoleSwingUpVectorEnv)
    assert envs.observation_space.shape == (8, 5) and envs.action_space.shape == (8, 1)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (8, 5) and obs.dtype == np.float32 and info["state"].shape == (8, 4)
    obs, rewards, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape == (8, 5) and rewards.shape == (8,) and terminated.dtype == bool and truncated.dtype == bool
    assert envs.observation_space.contains(obs)


def test_each_copy_is_the_single_environment():
    """Random starts and white noise, 200 random actions: every copy's observations and rewards are those of a
    single environment driven from the same start with the same actions and disturbance."""
    noise = WhiteNoise(seed=None)
    envs = CartPoleSwingUpVectorEnv(4, initial="random-hanging", initial_noise=0.3, disturbance=noise)
    obs, info = envs.reset(seed=3)
    singles = [CartPoleSwingUpEnv(initial="random-hanging", disturbance=noise) for _ in range(4)]
    for i, env in enumerate(singles):
        env.reset(seed=0)
        env.state = info["state"][i].copy()
        env._disturbance_forces = envs._disturbance_forces[i].copy()
    actions = np.random.default_rng(0).uniform(-1, 1, (200, 4, 1)).astype(np.float32)
    running = np.ones(4, bool)  # until a copy's episode ends (the vector environment then restarts it)
    compared = 0
    for a in actions:
        obs, rewards, terminated, truncated, info = envs.step(a)
        for i in np.flatnonzero(running):
            o, r, term, trunc, single_info = singles[i].step(a[i])
            np.testing.assert_allclose(info["state"][i], single_info["state"], atol=1e-9)
            np.testing.assert_allclose(obs[i], o, atol=1e-6)
            assert abs(rewards[i] - r) < 1e-8 and terminated[i] == term and truncated[i] == trunc
            compared += 1
        running &= ~(terminated | truncated)
    assert compared >= 200 and not running.all()  # long episodes, each ended by leaving the track


def test_a_finished_copy_restarts_on_the_next_step():
    envs = CartPoleSwingUpVectorEnv(3, max_episode_steps=5)
    envs.reset(seed=0)
    push = np.ones((3, 1), np.float32)
    for _ in range(4):
        _, _, terminated, truncated, _ = envs.step(push)
        assert not truncated.any() and not terminated.any()
    _, _, _, truncated, info = envs.step(push)
    assert truncated.all() and not np.allclose(info["state"][:, 2], np.pi)
    obs, rewards, terminated, truncated, info = envs.step(push)  # the action is ignored: a fresh start
    assert np.all(rewards == 0) and not terminated.any() and not truncated.any()
    np.testing.assert_array_equal(info["state"], np.tile([0.0, 0.0, np.pi, 0.0], (3, 1)))
    _, rewards, _, _, _ = envs.step(push)
    assert np.all(rewards < 0)


def test_same_step_autoreset_restarts_a_copy_in_the_step_that_ends_it():
    from gymnasium.vector import AutoresetMode

    envs = CartPoleSwingUpVectorEnv(3, max_episode_steps=5, autoreset_mode=AutoresetMode.SAME_STEP)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    first, _ = envs.reset(seed=0)
    push = np.ones((3, 1), np.float32)
    for _ in range(4):
        obs, _, _, truncated, info = envs.step(push)
        assert not truncated.any() and "final_obs" not in info
    obs, rewards, _, truncated, info = envs.step(push)
    assert truncated.all() and info["_final_obs"].all() and np.all(rewards < 0)
    np.testing.assert_array_equal(obs, first)  # the new episode's first observation, at once
    assert not np.allclose(info["final_obs"], first)  # the last one of the ended episode
    np.testing.assert_array_equal(info["state"], np.tile([0.0, 0.0, np.pi, 0.0], (3, 1)))
    _, rewards, _, truncated, _ = envs.step(push)  # the action counts: no step is lost to a reset
    assert np.all(rewards < 0) and not truncated.any()


def test_one_plant_per_copy():
    plants = [PlantParams(pole_mass=m) for m in (0.1, 0.2, 0.4)]
    envs = CartPoleSwingUpVectorEnv(3, params=plants)
    envs.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = envs.step(np.ones((3, 1), np.float32))
    theta = info["state"][:, 2]
    assert len(set(np.round(theta, 6))) == 3  # the same push swings each pole differently
    single = CartPoleSwingUpEnv(plants[2])
    single.reset(seed=0)
    for _ in range(20):
        _, _, _, _, one = single.step(np.ones(1, np.float32))
    np.testing.assert_allclose(info["state"][2], one["state"], atol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    ({"num_envs": 0}, "num_envs"),
    ({"num_envs": 2, "params": [PlantParams()]}, "plants for 2"),
    ({"num_envs": 2, "params": [PlantParams(), PlantParams(substeps=20)]}, "substeps"),
    ({"num_envs": 2, "initial": "sideways"}, "initial state"),
])
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(InvalidValue, match=message):
        CartPoleSwingUpVectorEnv(**kwargs)
