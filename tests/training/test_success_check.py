"""The early-stopped behavioural-success check gives the full rollout's answer, and the true Q0 is the
discounted return the environment gives the same policy."""

import math

import jax
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.controllers.policy import PolicyController
from invpend.envs.gym_env import CartPoleSwingUpEnv
from invpend.rig.params import PlantParams
from invpend.training.config import TrainConfig
from invpend.training.episode import episode_success, init_carry, make_policy_rollout, make_success_check, make_true_q0
from invpend.training.presets import apply_preset

pytestmark = pytest.mark.usefixtures("float64")


def config(**changes):
    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"))
    return cfg.replace(**changes)


@pytest.mark.parametrize("changes", [
    {},                                                                  # fails: the untrained actor never swings up
    {"success_angle": 4.0, "plant": PlantParams(track_limit=1e9)},     # always "balanced": succeeds
    {"success_angle": 4.0},                                             # fails only if it leaves the track
    {"success_within": 24.9, "success_angle": 2.5},
])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_early_stopped_check_matches_the_full_rollout(changes, seed):
    cfg = config(seed=seed, **changes)
    actor = init_carry(cfg).agent.actor
    states, _, _ = jax.jit(make_policy_rollout(cfg))(actor)
    assert bool(jax.jit(make_success_check(cfg))(actor)) == bool(episode_success(states, cfg))


def test_true_q0_is_the_environments_discounted_return():
    cfg = apply_preset(config(seed=3), "fast")  # terminal value of hanging for ever: the bootstrap counts
    carry = init_carry(cfg)
    true_q0, q0 = (float(v) for v in jax.jit(make_true_q0(cfg))(carry.agent))
    params = jax.device_get(carry.agent.actor)["params"]
    layers = [(np.asarray(params[f"Dense_{i}"]["kernel"]), np.asarray(params[f"Dense_{i}"]["bias"])) for i in range(3)]
    policy = PolicyController(layers, ["relu", "relu", "tanh"], cfg.plant.force_limit)
    env = CartPoleSwingUpEnv()
    obs, info = env.reset(seed=0)
    ret, gamma, t = 0.0, cfg.agent_config.discount, 0
    while True:
        obs, r, terminated, truncated, info = env.step(np.array([policy(0.0, info["state"]) / cfg.plant.force_limit]))
        ret += gamma**t * r
        t += 1
        if terminated:
            ret += gamma**t * cfg.agent_config.terminal_value
        if terminated or truncated:
            break
    assert true_q0 == pytest.approx(ret, rel=1e-4)
    assert math.isfinite(q0)
