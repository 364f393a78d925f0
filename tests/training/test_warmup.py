"""The warm-up by a classical controller (``TrainConfig.warmup``): its commands are the controller's, with the
noise asked for; they swing the pole up in the training episode; and after ``random_steps`` the agent acts."""

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.controllers.lqr import EnergySwingUp
from invpend.envs.task import TaskConfig
from invpend.runs.runner import warmup_controller
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry, make_episode_fn

pytestmark = pytest.mark.usefixtures("float64")

STEPS = 400  # 8 s: energy-LQR swings the pole up from hanging in about 3 s


@cache
def one_episode(warmup_noise: float, random_steps: int = STEPS):
    """The first training episode from hanging with energy-LQR's warm-up: (observations, actions, next ones)."""
    ac = AgentConfig.for_agent("improved-ddpg", replay_capacity=2 * STEPS, pool_capacity=2 * STEPS,
                               random_steps=random_steps)
    cfg = TrainConfig(seed=1, task=TaskConfig(duration=STEPS * 0.02), agent_config=ac,
                      warmup="energy-lqr", warmup_noise=warmup_noise)
    with jax.enable_x64(True):
        carry, stats = jax.jit(make_episode_fn(cfg, warmup=warmup_controller(cfg)))(init_carry(cfg))
    n = int(stats.length)
    data = jax.device_get(carry.replay.data)
    return data.obs[:n], data.action[:n, 0], data.next_obs[:n]


def states(obs):
    """(x, x_dot, theta, theta_dot) from observations [sin theta, cos theta, theta_dot, x, x_dot]."""
    return np.stack([obs[:, 3], obs[:, 4], np.arctan2(obs[:, 0], obs[:, 1]), obs[:, 2]], axis=1)


@pytest.mark.slow
def test_without_noise_the_commands_are_the_controllers_and_swing_the_pole_up():
    obs, action, next_obs = one_episode(0.0)
    assert len(action) == STEPS  # on the track to the end
    controller = EnergySwingUp()
    law, memory = jax.jit(controller.law()), controller.initial_memory()
    expected = []
    for s in states(obs):
        memory, force = law(memory, jnp.asarray(s))
        expected.append(float(force) / controller.params.force_limit)
    # the observations are float32: the law on them agrees with the one on the true state to rounding
    np.testing.assert_allclose(action, expected, atol=2e-3)
    assert np.all(np.abs(action) <= 1.0)
    assert next_obs[-1, 1] > 0.99 and abs(next_obs[-1, 2]) < 0.5  # upright at the end, and held


@pytest.mark.slow
def test_noise_is_added_with_the_standard_deviation_asked_for():
    quiet, _, _ = one_episode(0.0)
    obs, action, _ = one_episode(0.1)
    controller = EnergySwingUp()
    law, memory = jax.jit(controller.law()), controller.initial_memory()
    residual = []
    for s, a in zip(states(obs), action, strict=True):
        memory, force = law(memory, jnp.asarray(s))
        clean = float(force) / controller.params.force_limit
        if abs(clean) < 0.7:  # away from the clip at +-1
            residual.append(a - clean)
    assert len(residual) > 100
    assert 0.08 < np.std(residual) < 0.12 and abs(np.mean(residual)) < 0.02
    assert not np.allclose(obs[: len(quiet)][:50], quiet[:50])  # the noise moves the plant


@pytest.mark.slow
def test_the_agent_acts_after_random_steps():
    _, action, _ = one_episode(0.0, random_steps=100)
    _, expected, _ = one_episode(0.0)
    np.testing.assert_array_equal(action[:100], expected[:100])
    # from step 100 on the untrained actor acts, with its own exploration noise
    assert not np.allclose(action[100:110], expected[100:110], atol=1e-2)
