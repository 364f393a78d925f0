"""The Python face of a trained policy and of a run: ``invpend.load_policy(...).predict`` on the environment's
observations, one or a batch, with its memory of past commands; ``invpend.train`` with a callback that can stop it."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import invpend
from invpend.agents.config import AgentConfig
from invpend.controllers.policy import save_policy
from invpend.envs.task import OBSERVATION, TaskConfig
from invpend.errors import InvalidValue, PolicyError, UsageError
from invpend.runs.progress import read_progress
from invpend.runs.stopping import RunStatus
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry

K = 2
CFG = TrainConfig(seed=3, task=TaskConfig(duration=1.2),
                  agent_config=AgentConfig.for_agent("improved-ddpg", replay_capacity=5000, pool_capacity=600,
                                                     past_commands=K))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    with jax.enable_x64(True):
        actor = jax.device_get(init_carry(CFG).agent.actor)
    run = tmp_path_factory.mktemp("policy")
    save_policy(run, CFG.agent, CFG.plant.force_limit, actor, past_commands=K)
    return run


def _observations(n, seed=0):
    env = gym.make(invpend.ENV_ID, initial="anywhere")
    return np.stack([env.reset(seed=seed + i)[0] for i in range(n)])


def test_predict_takes_one_observation_or_a_batch_numpy_or_jax(folder):
    policy = invpend.load_policy(folder)
    obs = _observations(4)
    batch, state = policy.predict(obs)
    assert state is None and batch.shape == (4, 1) and batch.dtype == np.float32 and np.all(np.abs(batch) <= 1)
    policy.reset()
    np.testing.assert_allclose(policy.predict(jnp.asarray(obs))[0], batch, atol=1e-7)
    for i in range(4):
        policy.reset()
        one, _ = policy.predict(obs[i])
        assert one.shape == (1,)
        np.testing.assert_allclose(one, batch[i], atol=1e-6)


def test_predict_remembers_its_commands_as_the_closed_loop_does(folder):
    """A policy that observes its last commands gets them from predict's memory, step after step, as it does
    acting as a controller in the closed loop; reset and episode_start clear it."""
    policy, controller = invpend.load_policy(folder), invpend.load_policy(folder)
    env = gym.make(invpend.ENV_ID)
    obs, info = env.reset(seed=0)
    controller.reset()
    for _ in range(30):
        action, _ = policy.predict(obs)
        force = controller(0.0, info["state"])  # the controller reads the true state; this env has no encoders
        assert action[0] * CFG.plant.force_limit == pytest.approx(force, abs=1e-4)
        obs, _, _, _, info = env.step(action)
    assert np.any(policy.commands)


def test_a_batch_of_another_size_needs_a_reset(folder):
    policy = invpend.load_policy(folder)
    policy.predict(_observations(3))
    with pytest.raises(InvalidValue, match="reset"):
        policy.predict(_observations(2))
    policy.reset()
    assert policy.predict(_observations(2))[0].shape == (2, 1)


def test_episode_start_clears_the_memory_of_those_environments(folder):
    policy = invpend.load_policy(folder)
    obs = _observations(2)
    policy.predict(obs)
    after, _ = policy.predict(obs, episode_start=[True, False])
    policy.reset()
    fresh, _ = policy.predict(obs)
    assert after[0] == pytest.approx(fresh[0], abs=1e-7) and after[1] != pytest.approx(fresh[1], abs=1e-7)


@pytest.mark.parametrize("bad", [np.zeros(4), np.zeros((2, 6)), np.zeros((2, 2, 5)), np.full(5, np.nan)])
def test_observations_of_another_shape_or_not_finite_are_refused(folder, bad):
    with pytest.raises(InvalidValue, match="predict takes"):
        invpend.load_policy(folder).predict(bad)


def test_a_stochastic_prediction_is_refused_not_ignored(folder):
    with pytest.raises(InvalidValue, match="deterministic"):
        invpend.load_policy(folder).predict(np.zeros(5), deterministic=False)


def test_load_policy_takes_a_policy_file_and_names_the_seeds_of_a_run(folder, tmp_path):
    assert invpend.load_policy(folder / "policy.npz").past_commands == K
    assert invpend.load_policy(folder).meta["observation"][:5] == list(OBSERVATION)
    (tmp_path / "seed-0").mkdir()
    with pytest.raises(PolicyError, match="seeds"):
        invpend.load_policy(tmp_path)


@pytest.mark.compare
def test_sb3_evaluate_policy_runs_an_invpend_policy(folder):
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    from stable_baselines3.common.monitor import Monitor

    policy = invpend.load_policy(folder)
    env = Monitor(gym.make(invpend.ENV_ID, max_episode_steps=50))
    mean, _ = evaluation.evaluate_policy(policy, env, n_eval_episodes=2)
    assert np.isfinite(mean)


TINY = dict(max_episodes=4, seed=0, task=TaskConfig(duration=0.8), true_q0_every=100)


@pytest.mark.slow
def test_train_calls_back_each_episode_and_stops_when_told_then_resumes(tmp_path):
    cfg = invpend.make_config(preset="efficient", **TINY)
    seen = []
    run = invpend.train(cfg, tmp_path / "run", callback=lambda row: seen.append(row["episode"]) or len(seen) < 2)
    assert seen == [1, 2] and run.stopped_by == RunStatus.STOPPED and len(run.rows) == 2
    assert [r["episode"] for r in read_progress(run.out / "progress.csv")] == [1, 2]
    resumed = invpend.train(cfg, run.out, resume=True)
    assert len(resumed.rows) == 4 and resumed.stopped_by == RunStatus.MAX_EPISODES
    policy = resumed.policy()
    assert policy.predict(np.zeros(5))[0].shape == (1,)


@pytest.mark.slow
def test_train_refuses_a_folder_with_a_run_and_an_unknown_preset_or_field(tmp_path):
    cfg = invpend.make_config(preset="efficient", **TINY).replace(max_episodes=1)
    invpend.train(cfg, tmp_path / "run")
    with pytest.raises(UsageError, match="holds a run"):
        invpend.train(cfg, tmp_path / "run")
    with pytest.raises(InvalidValue, match="unknown preset"):
        invpend.train("no-such-preset", tmp_path / "other")
    with pytest.raises(InvalidValue, match="unknown agent"):
        invpend.make_config(agent="ppo")
    with pytest.raises(UsageError, match="no field"):
        invpend.make_config(preset="efficient", max_episode=3)


@pytest.mark.slow
@pytest.mark.learning
def test_the_guides_ten_lines_train_load_and_hold(tmp_path, monkeypatch, capsys):
    """The first example of docs/guide/python.md, run as written: the efficient preset's run stopped at a controller
    (the validation suite's starts and pushes held), its policy loaded and run in the Gymnasium environment for 25 s,
    upright at the end inside the rail."""
    import re
    from pathlib import Path

    guide = (Path(__file__).parents[2] / "docs" / "guide" / "python.md").read_text()
    code = re.search(r"```python\n(.*?)```", guide, re.S).group(1)
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "python.md", "exec"), {})
    words = capsys.readouterr().out.split()
    assert words[:2] == ["controller", "upright"] and abs(float(words[4])) < 3.5


def test_predict_from_encoders_estimates_the_velocities_as_the_closed_loop_does(folder):
    """On a rig with encoders, the closed loop gives the policy the encoders' positions and velocities estimated from
    them; predict_from_encoders, fed the same readings, acts as the policy did there, step by step."""
    from invpend.evaluation.simulate import simulate
    from invpend.rig.params import PlantParams
    from invpend.rig.plant import constants
    from invpend.rig.sensing import read_positions

    rig = PlantParams(x_resolution=1e-4, theta_counts=4096)
    controller, policy = invpend.load_policy(folder), invpend.load_policy(folder)
    traj = simulate(controller, rig, duration=1.0)
    c = constants(rig)
    policy.reset()
    for state, force in zip(traj.states[:-1], traj.force[:-1], strict=True):
        action, _ = policy.predict_from_encoders(np.asarray(read_positions(state, c)))
        assert action[0] * rig.force_limit == pytest.approx(force, abs=1e-4)
    with pytest.raises(InvalidValue, match="reset"):
        policy.predict_from_encoders(np.zeros((3, 2)))
    policy.reset()
    batch, _ = policy.predict_from_encoders(np.zeros((3, 2)))
    assert batch.shape == (3, 1)
    with pytest.raises(InvalidValue, match="readings"):
        policy.predict_from_encoders(np.zeros(3))
