"""``invpend/CartPoleRig-v0`` on an emulated rig: homed, checked as an environment where real time allows, driven by a
controller's ``predict`` to a swing-up, and disabled when closed."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import env_checker
from rig_emulation import emulated

import invpend
from invpend.deploy.rig_env import CartPoleRigEnv
from invpend.errors import InvalidValue
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, write_rig

pytestmark = pytest.mark.slow


def test_the_rig_environment_homes_passes_the_checks_real_time_allows_and_swings_up(tmp_path):
    path = tmp_path / "rig.toml"
    plant = PlantParams(track_limit=1.0)
    write_rig(path, RigFile(plant))
    with emulated(path) as (link, _):
        env = gym.make(invpend.RIG_ENV_ID, rig_file=str(path), link=link)
        # gymnasium's checks, but for the reset's determinism under a seed: a real rig's homing ends a few counts
        # apart each time, and its steps are not repeatable (the spec says nondeterministic, which skips that check)
        base = env.unwrapped
        for check in (env_checker.check_reset_return_type, env_checker.check_reset_options):
            check(base)
        obs, info = env.reset(seed=0)
        assert base.observation_space.contains(obs) and abs(info["state"][0]) < 0.01
        controller = invpend.make_controller("energy-lqr", plant)
        held = 0
        for _ in range(base.max_episode_steps):
            action, _ = controller.predict(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            assert math.isfinite(reward) and info["stopped"] is None
            held = held + 1 if math.cos(info["state"][2]) > math.cos(0.2) else 0
            if terminated or truncated:
                break
        assert truncated and held > 2 / base.dt  # upright for the last two seconds at least
        env.close()
        assert base.closed


def test_homing_brings_a_displaced_cart_back_and_fails_in_one_line_when_it_cannot(tmp_path):
    path = tmp_path / "rig.toml"
    write_rig(path, RigFile(PlantParams(track_limit=1.0)))
    with emulated(path) as (link, _):
        env = CartPoleRigEnv(str(path), link)
        env.reset()
        for _ in range(15):  # 0.3 s of full force: the cart runs off towards +x
            *_, info = env.step(np.ones(1))
        assert info["state"][0] > 0.3
        _, info = env.reset()
        assert abs(info["state"][0]) < 0.01  # home again, the pole hanging still
        for _ in range(15):
            env.step(np.ones(1))
        env.homing_timeout = 0.5
        with pytest.raises(InvalidValue, match="^homing did not bring the cart within 1 cm of the centre in 0.5 s$"):
            env.reset()
        with pytest.raises(InvalidValue, match="reset it first"):
            env.step(np.zeros(1))
        env.close()


def test_a_rig_environment_on_a_silent_link_fails_in_one_line(tmp_path):
    path = tmp_path / "rig.toml"
    write_rig(path, RigFile(PlantParams()))
    with pytest.raises(InvalidValue, match="^no rig answers at udp:127.0.0.1:9"):
        gym.make(invpend.RIG_ENV_ID, rig_file=str(path), link="udp:127.0.0.1:9")
