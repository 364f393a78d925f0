"""Careless inputs of a third hour (issue 54): contradictory facts, periods that disagree, the Python API's
arguments at its door, numbers from numpy. Each is answered in one line (exit code 2 on the command line, a
``ValueError`` or ``TypeError`` naming the argument in Python), before any work and with nothing written."""

import math

import numpy as np
import pytest
from test_careless_inputs import refused

from invpend.cli import main
from invpend.errors import ConfigError, InvalidValue
from invpend.rig.params import PlantParams


def _log(path, rows=1001, period=0.02):
    lines = ["t,command,x,theta"] + [f"{k * period:.3f},{math.sin(k / 7):.4f},0,3.14159" for k in range(rows)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_contradictory_facts_on_the_command_are_refused(tmp_path, capsys):
    log, out = _log(tmp_path / "log.csv"), tmp_path / "out.toml"
    refused(capsys, ["identify", str(log), "--command-unit", "duty", "--command-gain", "4.5", "--set",
                     "force_limit=10", "--out", str(out)], "more than full duty gives")
    refused(capsys, ["excite", "--command-unit", "duty", "--command-gain", "4.5", "--set", "force_limit=10",
                     "--out", str(tmp_path / "signal.csv")], "more than full duty gives")
    refused(capsys, ["identify", str(log), "--command-gain", "4.5", "--out", str(out)],
            "a command in newtons has a gain of 1")
    refused(capsys, ["excite", "--command-gain", "4.5", "--out", str(tmp_path / "signal.csv")],
            "--command-unit V or duty")
    # a rig file's force limit is a fact: full duty at 4.5 N/unit cannot give its 10 N
    (tmp_path / "rig.toml").write_text('[plant]\nforce_limit = 10.0\ntrack_limit = 0.4\n'
                                       '[facts]\nnames = ["force_limit", "track_limit"]\n')
    refused(capsys, ["identify", str(log), "--rig", str(tmp_path / "rig.toml"), "--command-unit", "duty",
                     "--command-gain", "4.5", "--out", str(tmp_path / "new.toml")], "force_limit=10 N")
    assert not out.exists() and not (tmp_path / "signal.csv").exists() and not (tmp_path / "new.toml").exists()


def test_a_config_files_plant_and_a_rig_files_that_differ_are_refused(tmp_path, capsys):
    from invpend.runs.config_file import resolve

    (tmp_path / "rig.toml").write_text("[plant]\ntrack_limit = 0.4\n")
    (tmp_path / "config.toml").write_text("[plant]\ncart_mass = 2.0\n")
    with pytest.raises(ConfigError, match=r"differ \(cart_mass: 2 against 0.46\)"):
        resolve("ddpg", "fast", config_file=tmp_path / "config.toml", rig=tmp_path / "rig.toml")
    refused(capsys, ["train", "--config", str(tmp_path / "config.toml"), "--rig", str(tmp_path / "rig.toml"),
                     "--out", str(tmp_path / "run")], "give the plant once")
    assert not (tmp_path / "run").exists()
    (tmp_path / "same.toml").write_text("[plant]\ntrack_limit = 0.4\n")  # the same plant twice is one plant
    assert resolve("ddpg", "fast", config_file=tmp_path / "same.toml", rig=tmp_path / "rig.toml").plant.track_limit \
        == 0.4


def test_periods_that_disagree_are_refused(tmp_path, capsys):
    refused(capsys, ["excite", "--set", "control_period=0.1", "--out", str(tmp_path / "signal.csv")],
            "0.5 to 50 ms a row")
    forces = tmp_path / "forces.csv"
    forces.write_text("t,force\n" + "".join(f"{k * 0.02:.2f},1.0\n" for k in range(50)))
    refused(capsys, ["simulate", "--controller", "open-loop", "--forces", str(forces), "--set",
                     "control_period=0.005"], "20 ms apart")
    assert main(["simulate", "--controller", "open-loop", "--forces", str(forces)]) == 0  # at its own period
    assert not (tmp_path / "signal.csv").exists()


def test_a_policy_runs_only_at_its_own_period_in_python_too():
    from invpend import simulate
    from invpend.controllers.policy import PolicyController

    w = [(np.zeros((5, 1), np.float32), np.zeros(1, np.float32))]
    policy = PolicyController(w, ["tanh"], 15.0, control_period=0.005)
    with pytest.raises(InvalidValue, match="acts every 5 ms .* 20 ms"):
        simulate(policy, PlantParams())
    assert len(simulate(policy, PlantParams(control_period=0.005), duration=0.1).t) == 21
    with pytest.raises(InvalidValue, match="finite state"):
        policy(0.0, [0.0, 0.0, math.nan, 0.0])


def test_the_python_api_checks_its_arguments_at_its_door(tmp_path):
    import gymnasium as gym

    import invpend
    from invpend import make_config, make_controller, simulate
    from invpend.envs.gymnax_env import CartPoleSwingUp

    for call in (lambda: make_config(rig=1), lambda: gym.make(invpend.ENV_ID, rig_file=5)):
        with pytest.raises(ValueError, match="is not a path"):
            call()
    with pytest.raises(ValueError, match="plant must be a PlantParams"):
        make_config(plant={"cart_mass": 1.0})
    with pytest.raises(ValueError, match="params must be a PlantParams"):
        make_controller("lqr", "rig.toml")
    with pytest.raises(ValueError, match="params must be a PlantParams"):
        simulate(make_controller("lqr"), params={"cart_mass": 1.0})
    with pytest.raises(ValueError, match="track_guard must be True or False"):
        CartPoleSwingUp(track_guard="false")
    with pytest.raises(ValueError, match="must take \\(t, state\\)"):
        simulate(lambda: 0.0)

    def push(t, state):  # a plain function is a controller, as the Python guide says
        return 1.0 if t < 0.1 else 0.0

    run = simulate(push, duration=0.5)
    assert run.force[0] == 1.0 and run.states[-1, 0] > 0


def test_identify_in_python_checks_its_arguments_before_the_fit():
    from invpend.identify.fit import identify
    from invpend.identify.log import RigLog

    t = np.arange(1001) * 0.02
    log = RigLog(t, np.sin(t), np.zeros_like(t), np.full_like(t, math.pi))
    for kwargs, needle in (({"command_gain": -1}, "command_gain must be a positive number"),
                           ({"known": ("wheel",)}, "known must be a tuple"),
                           ({"facts": {"cart_mass": 1}}, "facts must be a PlantParams"),
                           ({"progress": 3}, "progress must be a function")):
        with pytest.raises(ValueError, match=needle):
            identify(log, **kwargs)
    with pytest.raises(ValueError, match="logs must be a RigLog"):
        identify("log.csv")


def test_numbers_from_numpy_are_numbers():
    from invpend.envs.task import TaskConfig

    plant = PlantParams(cart_mass=np.float32(0.5), theta_counts=np.int64(4096), x_resolution=np.float64(1e-4))
    assert plant.cart_mass == 0.5 and type(plant.cart_mass) is float and type(plant.theta_counts) is float
    task = TaskConfig(duration=np.float32(10.0), theta_weight=np.int64(5))
    assert type(task.duration) is float and type(task.theta_weight) is float
    with pytest.raises(InvalidValue):
        PlantParams(cart_mass=np.bool_(True))


def test_a_callback_of_the_wrong_signature_is_refused_before_any_work(tmp_path):
    from invpend import train

    with pytest.raises(TypeError, match="must take one argument"):
        train("efficient", tmp_path / "run", callback=lambda _locals, _globals: True)
    assert not (tmp_path / "run").exists()


def test_train_takes_sb3s_progress_bar_and_verbose_checked_before_any_work(tmp_path):
    from invpend import train

    with pytest.raises(TypeError, match="progress_bar must be True or False"):
        train("efficient", tmp_path / "run", progress_bar="yes")
    with pytest.raises(ValueError, match="verbose must be 0"):
        train("efficient", tmp_path / "run", verbose=2)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_train_shows_its_progress_when_asked(tmp_path, capsys):
    from invpend import make_config, train
    from invpend.envs.task import TaskConfig

    cfg = make_config("ddpg", "efficient", stop="none", max_episodes=3, task=TaskConfig(duration=2), eval_every=2)
    seen = []
    run = train(cfg, tmp_path / "run", progress_bar=True, verbose=1, callback=seen.append)
    err = capsys.readouterr().err
    assert len(seen) == len(run.rows) == 3  # the user's callback still called with every row
    assert "training ddpg" in err and "3/3" in err and "validation" in err and "stopped by" in err  # the bar's
    train(cfg.replace(max_episodes=2), tmp_path / "quiet-bar", verbose=1)  # no bar: a line per evaluation
    err = capsys.readouterr().err
    assert "episode 2: reward" in err and "validation" in err and "━" not in err
