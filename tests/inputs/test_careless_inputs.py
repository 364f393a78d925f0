"""Careless inputs of a first hour (issue 43, in part): an output on its own input, a FIFO, a byte order mark, rows out
of order, numbers beyond what does harm, a name given twice, the Python API's arguments and the environment's action.
Each is answered in one line (exit code 2 on the command line), before any work."""

import math
import os

import numpy as np
import pytest

from invpend.cli import main
from invpend.errors import ConfigError, InvalidValue, ParameterError, UsageError, shown, whole_number
from invpend.identify.log import read_log
from invpend.rig.params import PlantParams


def refused(capsys, argv, needle):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("invpend: error: ") and needle in err, err
    return err


def _log(path, rows=1001, period=0.02, first=""):
    lines = ["t,command,x,theta"] + [f"{k * period:.2f},0,0,3.14159" for k in range(rows)]
    path.write_text(first + "\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_an_output_on_an_input_or_on_another_output_is_refused_and_nothing_is_touched(tmp_path, capsys):
    log = _log(tmp_path / "log.csv")
    before = log.read_text()
    refused(capsys, ["identify", str(log), "--out", str(log)], "same file as the log")
    refused(capsys, ["identify", str(log), "--out", str(tmp_path / "fit.png"), "--plot",
                     str(tmp_path / "." / "fit.png")], "same file")
    (tmp_path / "guess.toml").write_text("[plant]\ntrack_limit = 0.4\n")
    refused(capsys, ["excite", "--rig", str(tmp_path / "guess.toml"), "--out", str(tmp_path / "guess.toml")],
            "same file as the rig file")
    os.symlink(log, tmp_path / "link.csv")  # the same file by another name
    refused(capsys, ["identify", str(tmp_path / "link.csv"), "--out", str(log)], "same file")
    assert log.read_text() == before and sorted(p.name for p in tmp_path.iterdir()) == ["guess.toml", "link.csv",
                                                                                          "log.csv"]


def test_an_export_over_its_own_runs_files_is_refused(tmp_path, capsys):
    run = _policy_folder(tmp_path / "run")
    before = (run / "policy.json").read_text()
    refused(capsys, ["export", str(run), "--format", "c", "--out", str(run / "policy.json")],
            "same file as the run's policy.json")
    refused(capsys, ["export", str(run), "--format", "onnx", "--out", str(run / "config.toml")],
            "same file as the run's config.toml")
    assert (run / "policy.json").read_text() == before


def test_a_fifo_is_refused_instead_of_waited_on(tmp_path):
    fifo = tmp_path / "log.csv"
    os.mkfifo(fifo)
    with pytest.raises(InvalidValue, match="not a regular file"):
        read_log(fifo)
    from invpend.host.files import read_toml

    with pytest.raises(ConfigError, match="not a regular file"):
        read_toml(fifo)


def test_a_byte_order_mark_is_read_past(tmp_path):
    assert read_log(_log(tmp_path / "log.csv", first="\ufeff")).t.size == 1001
    from invpend.host.files import read_toml

    (tmp_path / "c.toml").write_bytes(b"\xef\xbb\xbf[plant]\ncart_mass = 2.0\n")
    assert read_toml(tmp_path / "c.toml") == {"plant": {"cart_mass": 2.0}}


def test_rows_out_of_order_are_named_as_such(tmp_path):
    path = tmp_path / "log.csv"
    lines = ["t,command,x,theta"] + [f"{k * 0.02:.2f},0,0,3" for k in range(1001)]
    lines[501], lines[502] = lines[502], lines[501]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InvalidValue, match="out of order: t = 10 s follows t = 10.02 s"):
        read_log(path)


def test_a_long_bad_row_is_not_echoed_whole(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,command,x,theta\n0," + "9" * 5000 + "x,0,0\n")
    with pytest.raises(InvalidValue) as e:
        read_log(path)
    assert len(str(e.value)) < 200 and "..." in str(e.value)
    assert len(shown(list(range(1000)))) == 60


@pytest.mark.parametrize(("name", "value", "needle"), [
    ("substeps", 100_000_000, "substeps must be a whole number from 1 to 1000"),
    ("cart_mass", 1e-300, "cart_mass must be from 1e-12 to 10000 kg"),
    ("pole_mass", 1e300, "pole_mass must be from"), ("pole_half_length", 1e-9, "pole_half_length must be from"),
])
def test_numbers_beyond_what_does_harm_are_refused(name, value, needle):
    with pytest.raises(ParameterError, match=needle):
        PlantParams(**{name: value})


def test_a_simulation_of_a_thousand_centuries_is_refused_before_it_asks_for_memory():
    from invpend import make_controller, simulate

    with pytest.raises(InvalidValue, match="duration must be from 0 to 3600 s"):
        simulate(make_controller("lqr", PlantParams()), duration=1e12)


def test_semantics_refused(tmp_path, capsys):
    refused(capsys, ["simulate", "--set", "cart_mass=1", "--set", "cart_mass=2"], "cart_mass is given twice")
    refused(capsys, ["excite", "--noise", "0.01", "--out", str(tmp_path / "s.csv")], "--noise is --simulate's")
    from invpend.training.config import TrainConfig

    for angle in (0.0, -0.1, math.nan):
        with pytest.raises(InvalidValue, match="success_angle must be a positive number"):
            TrainConfig(success_angle=angle)
    assert list(tmp_path.iterdir()) == []


def test_numpy_numbers_stand_for_whole_numbers_and_are_written_as_python_ones():
    from invpend import make_config
    from invpend.runs.config_file import to_toml

    assert whole_number("n", np.int32(3)) == 3 and type(whole_number("n", np.int64(3))) is int
    cfg = make_config("sac", "efficient", seed=np.int64(4), max_episodes=np.int32(7))
    assert cfg.seed == 4 and type(cfg.seed) is int and "seed = 4" in to_toml(cfg)
    assert cfg.agent_config.replace(minibatch=np.int64(64)).minibatch == 64
    with pytest.raises(InvalidValue):
        whole_number("n", np.float64(3.0))


def test_the_python_train_checks_its_arguments_before_any_work(tmp_path):
    from invpend import train

    class SB3Like:
        def on_step(self):
            return True

    with pytest.raises(TypeError, match="callback must be a function"):
        train("efficient", tmp_path / "a", callback=3)
    with pytest.raises(TypeError, match="Stable-Baselines3 callback object"):
        train("efficient", tmp_path / "a", callback=SB3Like())
    (tmp_path / "file").write_text("x")
    with pytest.raises(UsageError, match="it is a file"):
        train("efficient", tmp_path / "file")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UsageError, match="holds none"):
        train("efficient", tmp_path / "empty", resume=True)
    with pytest.raises(TypeError, match="out must be"):
        train("efficient", 42)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "file"] and not any((tmp_path / "empty").iterdir())


def test_the_environment_checks_the_actions_shape():
    import gymnasium as gym

    import invpend

    env = gym.make(invpend.ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(InvalidValue, match="one value"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(InvalidValue, match="a number"):
        env.step("left")
    assert math.isfinite(env.step(np.zeros(1, np.float32))[1])


def test_a_write_that_fails_for_the_machines_reasons_ends_in_one_line_and_leaves_no_file(tmp_path, capsys,
                                                                                         monkeypatch):
    """A full disk under ``simulate --out``: the atomic write fails, one line, exit 2, and neither the file nor its
    temporary is left; an OSError of a write anywhere else in a command is answered the same way."""
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    refused(capsys, ["simulate", "--controller", "lqr", "--out", str(tmp_path / "run.csv")],
            "cannot write " + str(tmp_path / "run.csv") + ": No space left on device")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    from invpend.evaluation.simulate import Trajectory

    def read_only(self, path):
        raise OSError(errno.EROFS, "Read-only file system", str(path))

    monkeypatch.setattr(Trajectory, "save_csv", read_only)
    refused(capsys, ["simulate", "--controller", "lqr", "--out", str(tmp_path / "run.csv")], "Read-only file system")


def test_a_run_killed_before_its_configuration_is_written_leaves_no_folder(tmp_path, monkeypatch):
    import invpend.runs.runner as runner

    def killed(path, write, durable=True):  # the kill comes while config.toml is written
        assert path.parent.exists()
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "atomic_write", killed)
    with pytest.raises(KeyboardInterrupt):
        runner.train("efficient", tmp_path / "runs" / "a")
    assert list((tmp_path / "runs").iterdir()) == []  # neither the run's folder nor the one it was made in


def _policy_folder(folder):
    import jax

    from invpend.agents.config import AgentConfig
    from invpend.controllers.policy import save_policy
    from invpend.runs.config_file import to_toml
    from invpend.training.config import TrainConfig
    from invpend.training.episode import init_carry

    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg", hidden=(8, 8)))
    folder.mkdir()
    save_policy(folder, cfg.agent, cfg.plant.force_limit, jax.device_get(init_carry(cfg).agent.actor))
    (folder / "config.toml").write_text(to_toml(cfg))
    return folder


@pytest.mark.parametrize(("spoil", "needle"), [
    (lambda meta, z: meta.update(activations=["relu", "swish", "tanh"]), "activations must be 3 of relu, tanh"),
    (lambda meta, z: z.update(w1=np.zeros((7, 8), np.float32)), "layer 1's weights (7, 8)"),
    (lambda meta, z: z.update(w2=np.full((8, 1), np.nan, np.float32)), "layer 2 holds a weight that is not finite"),
    (lambda meta, z: z.update(w2=np.zeros((8, 2), np.float32), b2=np.zeros(2, np.float32)), "gives 2 outputs"),
    (lambda meta, z: meta.update(force_limit=-3.0), "force_limit must be a positive number"),
])
def test_a_policy_file_is_checked_as_a_network_on_load_and_export(tmp_path, capsys, spoil, needle):
    import json

    from invpend import load_policy
    from invpend.errors import PolicyError

    folder = _policy_folder(tmp_path / "run")
    meta = json.loads((folder / "policy.json").read_text())
    with np.load(folder / "policy.npz") as arrays:
        z = dict(arrays)
    spoil(meta, z)
    (folder / "policy.json").write_text(json.dumps(meta))
    np.savez(folder / "policy.npz", **z)
    with pytest.raises(PolicyError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load_policy(folder)
    refused(capsys, ["export", str(folder), "--format", "c", "--out", str(tmp_path / "p.c")], needle)
    assert not (tmp_path / "p.c").exists()


@pytest.mark.parametrize(("name", "initial", "steps"), [("lqr", "upright", 300), ("pid", "upright", 300),
                                                        ("energy-lqr", "hanging", 1250)])
def test_a_classical_controller_predicts_as_a_policy_does(name, initial, steps):
    """``predict(obs)`` on the environment's observations, as SB3's ``evaluate_policy`` calls it: the controller
    balances (or swings up and balances) the Gymnasium environment it never saw the state of."""
    import gymnasium as gym

    import invpend
    from invpend import make_controller

    env = gym.make(invpend.ENV_ID, initial=initial)
    controller = make_controller(name, PlantParams())
    obs, _ = env.reset(seed=0)
    action, state = controller.predict(obs, episode_start=np.ones(1, bool))
    assert action.shape == (1,) and action.dtype == np.float32 and state is None
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(controller.predict(obs)[0])
        assert not terminated
    assert abs(math.atan2(obs[0], obs[1])) < 0.2
    batch, _ = controller.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1) and np.all(np.abs(batch) <= 1)


@pytest.mark.slow
def test_a_step_budget_stops_a_run_and_a_run_resumes_from_its_folder_alone(tmp_path):
    """``total_steps`` ends the run after the episode that reaches it (status max_steps); ``train(out=DIR,
    resume=True)`` reads the run's configuration from its folder and extends nothing it was not asked to."""
    from invpend import make_config, train
    from invpend.envs.task import TaskConfig
    from invpend.runs.stopping import RunStatus

    cfg = make_config("ddpg", "efficient", stop="none", max_episodes=50, total_steps=150, seed=1, checkpoint_every=1,
                      task=TaskConfig(duration=2), true_q0_every=50)
    run = train(cfg, tmp_path / "run")
    assert run.stopped_by == RunStatus.MAX_STEPS and run.rows[-1]["steps"] >= 150 > run.rows[-2]["steps"]
    again = train(out=tmp_path / "run", resume=True)  # nothing left to do: the budget is spent
    assert again.stopped_by == RunStatus.MAX_STEPS and again.rows == run.rows
    with pytest.raises(TypeError, match="config must be a TrainConfig"):
        train(3.5, tmp_path / "other")


def test_reset_with_a_seed_varies_a_random_start_and_not_hanging():
    import gymnasium as gym

    import invpend

    def start(initial, seed):
        return gym.make(invpend.ENV_ID, initial=initial).reset(seed=seed)[1]["state"]

    assert not np.array_equal(start("random-hanging", 0), start("random-hanging", 1))
    np.testing.assert_array_equal(start("random-hanging", 3), start("random-hanging", 3))
    np.testing.assert_array_equal(start("hanging", 0), start("hanging", 1))


@pytest.mark.parametrize(("kind", "values", "needle"), [
    ("agent", {"replay_capacity": 10**12}, "replay_capacity"), ("agent", {"hidden": (10**6, 64)}, "hidden must be"),
    ("agent", {"updates_per_step": 10**6}, "updates_per_step"), ("agent", {"model_ensemble": 10**4}, "model_ensemble"),
    ("task", {"duration": -1.0}, "duration must be"), ("train", {"max_episodes": 10**12}, "max_episodes"),
    ("train", {"seed": 2**40}, "seed"), ("train", {"randomize": ("obs_noise=0:0.01",) * 100}, "at most 64"),
])
def test_counts_and_sizes_beyond_what_does_harm_are_refused(kind, values, needle):
    from invpend.agents.config import AgentConfig
    from invpend.envs.task import TaskConfig
    from invpend.training.config import TrainConfig

    with pytest.raises(InvalidValue, match=needle):
        {"agent": AgentConfig.for_agent, "task": TaskConfig, "train": TrainConfig}[kind](
            *(("sac",) if kind == "agent" else ()), **values)


def test_an_episode_of_too_many_steps_at_the_rigs_period_is_refused():
    from invpend.envs.task import TaskConfig
    from invpend.rig.params import PlantParams
    from invpend.training.config import TrainConfig

    TrainConfig(task=TaskConfig(duration=20_000.0))  # 1,000,000 steps at 20 ms
    with pytest.raises(InvalidValue, match="2000000 steps; at most"):
        TrainConfig(task=TaskConfig(duration=20_000.0), plant=PlantParams(control_period=0.01))


def test_grids_and_ranges_of_whole_effects_are_whole_and_bounded(tmp_path, capsys):
    refused(capsys, ["train", "--randomize", "action_delay=0:1.5", "--out", str(tmp_path / "run")],
            "range's ends must be whole numbers")
    refused(capsys, ["robustness", "--controller", "lqr", "--grid", "actuator_lag=0:0.05:100000", "--out",
                     str(tmp_path / "maps")], "N must be from 2 to 101 points")
    refused(capsys, ["train", "--seeds", ",".join(map(str, range(2000))), "--out", str(tmp_path / "run")],
            "at most 1000 seeds")
    assert list(tmp_path.iterdir()) == []


def test_gym_make_with_a_horizon_beyond_the_tasks_gives_episodes_of_that_length():
    """``gym.make(ENV_ID, max_episode_steps=N)`` truncates at N, beyond the task's 1250 steps too, never silently at
    1250; an environment made directly keeps its own horizon; a seeded disturbance is drawn on as it would have been
    drawn at once."""
    import gymnasium as gym

    import invpend
    from invpend.envs.gym_env import CartPoleSwingUpEnv
    from invpend.rig.disturbances import WhiteNoise

    def length(env):
        env.reset(seed=0)
        for k in range(1, 3000):
            *_, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
            if terminated or truncated:
                return k, truncated

    assert length(gym.make(invpend.ENV_ID, max_episode_steps=2000)) == (2000, True)
    assert length(gym.make(invpend.ENV_ID)) == (1250, True)
    assert length(gym.make(invpend.ENV_ID, max_episode_steps=300)) == (300, True)
    assert length(CartPoleSwingUpEnv()) == (1250, True)
    env = CartPoleSwingUpEnv(disturbance=WhiteNoise(seed=1))
    env.reset(seed=0)
    env._draw_further()
    np.testing.assert_array_equal(env._disturbance_forces, WhiteNoise(seed=1).forces(2500, env.dt))


def test_durations_beyond_what_does_harm_are_refused_before_any_work(tmp_path, capsys):
    refused(capsys, ["animate", "--duration", "1000", "--out", str(tmp_path / "a.gif")], "more than a GIF of 5000")
    refused(capsys, ["robustness", "--controller", "lqr", "--grid", "pole_mass=0.1:0.2:2", "--duration", "5000",
                     "--out", str(tmp_path / "maps")], "duration must be from 0 to 600 s")
    refused(capsys, ["simulate", "--duration", "1e12"], "duration must be from 0 to 3600 s")
    assert list(tmp_path.iterdir()) == []


def test_a_forces_file_that_is_a_fifo_is_refused(tmp_path, capsys):
    os.mkfifo(tmp_path / "forces.csv")
    refused(capsys, ["simulate", "--controller", "open-loop", "--forces", str(tmp_path / "forces.csv")],
            "not a regular file")


@pytest.mark.slow
def test_a_full_disk_at_a_checkpoint_ends_the_run_in_one_line(tmp_path, capsys, monkeypatch):
    import errno

    import invpend.runs.runner as runner

    def full(path, row):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(runner, "append_progress", full)
    refused(capsys, ["train", "--agent", "ddpg", "--preset", "efficient", "--max-episodes", "1", "--out",
                     str(tmp_path / "run")], "No space left on device")
    assert not list(tmp_path.rglob("*.tmp")) and all(p.stat().st_size > 0 for p in tmp_path.rglob("*") if p.is_file())


def test_an_empty_rig_file_is_refused_not_taken_as_the_papers_plant(tmp_path, capsys):
    (tmp_path / "rig.toml").write_text("# nothing yet\n")
    refused(capsys, ["simulate", "--rig", str(tmp_path / "rig.toml"), "--duration", "1"], "is empty")


def test_reading_the_machines_cpu_leaves_no_file_open():
    """The provenance of a run reads /proc/cpuinfo; a user running with warnings as errors sees no ResourceWarning."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-W", "error::ResourceWarning", "-X", "dev", "-c",
                           "from invpend.host.provenance import _cpuinfo; import gc; _cpuinfo(); gc.collect()"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "ResourceWarning" not in done.stderr, done.stderr
