"""Stable-Baselines3 trains on the environment (needs the 'compare' extra)."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

pytestmark = [pytest.mark.compare, pytest.mark.slow]


def test_sb3_env_checker_and_td3_trains():
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.env_checker import check_env

    from invpend.envs.gym_env import CartPoleSwingUpEnv

    torch.set_num_threads(1)
    check_env(CartPoleSwingUpEnv(), warn=True)
    env = CartPoleSwingUpEnv(initial="random-upright", max_episode_steps=100)
    model = TD3("MlpPolicy", env, learning_starts=200, seed=0, policy_kwargs={"net_arch": [64, 64]},
                train_freq=1, gradient_steps=1, verbose=0)
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(total_timesteps=600)
    after = list(model.actor.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=False)), "TD3 updated its actor"
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1,) and np.all(np.abs(action) <= 1)
