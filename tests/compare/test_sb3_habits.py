"""Stable-Baselines3's habits (needs the 'compare' extra): its vector env renders, and its ``evaluate_policy`` takes
a classical controller as it takes a policy."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

pytestmark = pytest.mark.compare


def test_the_sb3_vec_env_renders_each_copy():
    from invpend.envs.sb3_vec_env import SB3VecEnv

    venv = SB3VecEnv(2, render_mode="rgb_array", initial="random-hanging")
    venv.reset()
    venv.step(np.zeros((2, 1), np.float32))
    images = venv.get_images()
    assert len(images) == 2 and all(i.ndim == 3 and i.shape[2] == 3 and i.dtype == np.uint8 for i in images)
    assert venv.render().shape[2] == 3  # SB3 tiles the copies' pictures
    assert SB3VecEnv(1).get_images() == [None]


def test_evaluate_policy_takes_a_classical_controller():
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    import invpend
    from invpend.rig.params import PlantParams

    env = Monitor(gym.make(invpend.ENV_ID, initial="random-upright", max_episode_steps=200))
    mean, _ = evaluate_policy(invpend.make_controller("lqr", PlantParams()), env, n_eval_episodes=3)
    assert mean > -20  # held upright for 4 s (leaving the track alone costs 100)
