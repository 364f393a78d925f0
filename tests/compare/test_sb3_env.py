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


def test_sb3_trains_on_the_native_vector_env_through_its_adapter():
    """SB3 refuses a Gymnasium VectorEnv; SB3VecEnv gives it the native one, with SB3's same-step resets."""
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.vec_env import VecMonitor

    from invpend.envs.sb3_vec_env import SB3VecEnv
    from invpend.envs.task import TaskConfig

    torch.set_num_threads(1)
    envs = VecMonitor(SB3VecEnv(4, task=TaskConfig(duration=1), max_episode_steps=50))
    envs.seed(0)
    obs = envs.reset()
    for _ in range(50):
        obs, _, dones, infos = envs.step(np.zeros((4, 1), np.float32))
    assert dones.all() and all(info["TimeLimit.truncated"] and "episode" in info for info in infos)
    assert infos[0]["terminal_observation"].shape == (5,) and np.allclose(obs[:, 1], -1.0)  # hanging again
    model = TD3("MlpPolicy", envs, learning_starts=100, seed=0, policy_kwargs={"net_arch": [64, 64]}, verbose=0)
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(total_timesteps=400)
    assert any(not torch.equal(a, b) for a, b in zip(before, model.actor.parameters(), strict=False))
