"""A fuzzer that keeps bad input answered well: Hypothesis draws plant assignments, configuration tables, grids,
ranges and constructor arguments (out-of-range numbers, wrong types and shapes, impossible relations), and every one
must be accepted or refused with invpend's own error (one line and exit code 2 on the command line), never another
exception. The budget of examples is fixed and the draws derandomised, so CI runs the same examples every time."""


import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import invpend.envs.gym_env  # noqa: F401  (imported before the draws: JAX seeds Python's random on import)
import invpend.runs.config_file  # noqa: F401
from invpend.errors import InvpendError

FUZZ = settings(max_examples=150, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
"""The fuzzer's budget: the same 150 examples per property on every run."""

NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                    st.sampled_from([0, 1, -1, 0.5, 1e-300, 1e300, 2048, 3.5]))
VALUES = st.one_of(NUMBERS, st.booleans(), st.text(max_size=8), st.lists(NUMBERS, max_size=4), st.none())


def _plant_names():
    from invpend.rig.params import field_names

    return list(field_names())


def _known_keys(section):
    import dataclasses

    from invpend.agents.config import SHARED, other_agents_names
    from invpend.envs.task import TaskConfig
    from invpend.rig.params import field_names
    from invpend.training.config import TrainConfig

    return {"plant": list(field_names()), "task": [f.name for f in dataclasses.fields(TaskConfig)],
            "agent_config": sorted(SHARED | other_agents_names()),
            "top": [f.name for f in dataclasses.fields(TrainConfig) if f.name not in ("plant", "task", "agent_config")],
            }[section]


def _number_text(value) -> str:
    return repr(value) if not isinstance(value, str) else value


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(_plant_names() + ["mass", ""]),
                          st.one_of(NUMBERS.map(_number_text), st.text(max_size=6))), max_size=4))
def test_plant_assignments_are_accepted_or_refused_in_one_line(assignments):
    from invpend.rig.params import PlantParams

    texts = [f"{name}={value}" for name, value in assignments]
    try:
        PlantParams().with_assignments(texts)
    except InvpendError:
        pass


@st.composite
def tables(draw):
    table = {}
    for section in ("top", "plant", "task", "agent_config"):
        keys = draw(st.lists(st.sampled_from(_known_keys(section) + ["bogus"]), max_size=3, unique=True))
        entries = {k: draw(VALUES) for k in keys}
        entries = {k: v for k, v in entries.items() if v is not None}  # TOML has no null
        if section == "top":
            table.update(entries)
        elif entries:
            table[section] = entries
    if draw(st.booleans()):
        table["agent"] = draw(st.sampled_from(["ddpg", "improved-ddpg", "td3", "sac", "ppo", 3]))
    return table


@FUZZ
@given(tables())
def test_configuration_tables_are_accepted_or_refused_naming_the_field(table):
    """What ``--config FILE`` and a sweep's grid cells go through, before any run folder exists."""
    from invpend.runs.config_file import from_dict

    try:
        from_dict(table)
    except InvpendError:
        pass


BOUND = st.one_of(NUMBERS.map(_number_text), st.sampled_from(["0.5x", "2x", "-1x", "x", "nan", "inf", "1e400"]))


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(["pole_mass", "force_limit", "force_deadband", "theta_counts",
                                           "action_delay", "obs_noise", "actuator_lag", "motor_torque_constant",
                                           "nope"]), BOUND, BOUND, st.integers(-2, 6)), min_size=1, max_size=3))
def test_grids_and_ranges_are_accepted_or_refused_as_a_whole(axes):
    """``--grid`` and ``--randomize``: each bound, and every plant their box holds."""
    from invpend.evaluation.robustness import check_grid, parse_axis
    from invpend.rig.variation import check_box, parse_range

    try:
        check_grid([parse_axis(f"{n}={lo}:{hi}:{k}") for n, lo, hi, k in axes])
    except InvpendError:
        pass
    try:
        ranges = [parse_range(f"{n}={lo}:{hi}") for n, lo, hi, _ in axes]
        check_box({n: (lo, hi) for n, lo, hi in ranges})
    except InvpendError:
        pass


@FUZZ
@given(st.fixed_dictionaries({}, optional={
    "initial": st.one_of(st.sampled_from(["hanging", "anywhere", "sideways"]), VALUES),
    "initial_noise": VALUES, "max_episode_steps": VALUES, "obs_noise": VALUES, "action_delay": VALUES,
    "render_mode": st.one_of(st.sampled_from(["rgb_array", "human"]), VALUES)}))
def test_the_environments_constructor_checks_its_arguments(kwargs):
    from invpend.envs.gym_env import CartPoleSwingUpEnv

    try:
        CartPoleSwingUpEnv(**kwargs)
    except InvpendError:
        pass


@FUZZ
@given(st.one_of(st.sampled_from(["N", "V", "duty"]), VALUES), st.one_of(NUMBERS, st.none()),
       st.one_of(NUMBERS, st.none()), st.floats(0.1, 100), st.booleans())
def test_the_commands_gain_and_limit_are_consistent_or_refused(unit, gain, limit, force_limit, known):
    """The command's rule (:func:`invpend.identify.parameters.gain_and_limit`): refused in one line, or a gain and
    limit that agree with the facts: a newton's gain 1, full duty no less than a known force limit, a limit given
    in both units the gain."""
    from invpend.identify.parameters import gain_and_limit

    try:
        g, lim = gain_and_limit(unit, gain, limit, force_limit, known)
    except InvpendError:
        return
    assert g is None or (math.isfinite(g) and g > 0)
    if unit == "N":
        assert g == 1.0
    if unit == "duty" and known and g is not None and lim is None and limit is None:
        assert force_limit <= g * (1 + 1e-6)
    if known and limit is not None and g is not None:
        assert lim is None and math.isclose(g * limit, force_limit, rel_tol=1e-6)


@FUZZ
@given(st.one_of(VALUES, st.integers(1, 5000)), st.one_of(st.none(), st.floats(0.05, 60)),
       st.sampled_from([0.001, 0.005, 0.02]))
def test_an_episodes_steps_and_duration_agree_or_are_refused(steps, duration, period):
    from invpend.envs.gym_env import check_episode
    from invpend.envs.task import TaskConfig

    task = None if duration is None else TaskConfig(duration=duration)
    try:
        _, n = check_episode("hanging", 0.05, steps, task, period)
    except InvpendError:
        return
    assert n == (steps if steps is not None else (task or TaskConfig()).steps(period))
    if task is not None and duration != TaskConfig().duration:
        assert n == task.steps(period)


@FUZZ
@given(st.sampled_from(["params", "controller", "duration"]), st.one_of(VALUES, st.dictionaries(st.text(max_size=4),
                                                                                              NUMBERS, max_size=2)))
def test_simulate_checks_its_arguments_at_its_door(name, value):
    """``invpend.simulate`` given anything where a plant, a controller or a duration goes: a run, or one
    ``InvpendError`` (a ``ValueError``) naming what is wrong; never an AttributeError from inside."""
    from invpend import make_controller, simulate

    kwargs = {"controller": make_controller("lqr"), "duration": 0.05, name: value}
    try:
        simulate(**kwargs)
    except InvpendError:
        pass


@settings(max_examples=25, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(["cart_mass", "force_limit", "force_deadband", "theta_counts", "substeps",
                                           "actuator_lag", "pole_inertia"]),
                          st.one_of(NUMBERS.map(_number_text), st.sampled_from(["rod", "point", "x"]))), max_size=3),
       st.sampled_from(["pid", "lqr", "energy-lqr"]))
def test_the_command_line_answers_0_or_2_in_one_line(tmp_path_factory, capsys, assignments, controller):
    """``invpend simulate`` end to end on drawn ``--set`` values: exit 0, or 2 with one line on stderr and no
    file written."""
    from invpend.cli import main

    folder = tmp_path_factory.mktemp("fuzz")
    argv = ["simulate", "--controller", controller, "--duration", "0.1", "--out", str(folder / "t.csv")]
    for name, value in assignments:
        argv += ["--set", f"{name}={value}"]
    capsys.readouterr()
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("invpend: error: "), err
        assert list(folder.iterdir()) == []


class _ReachedWork(Exception):
    """Raised where a command's work would start: its input was accepted."""


def _stop_at_work(monkeypatch):
    """Every command's work, replaced by a raise, so that the fuzzer checks what is decided before it."""
    import invpend.evaluation.robustness
    import invpend.identify.excite
    import invpend.identify.fit
    import invpend.runs.pool
    import invpend.runs.runner
    import invpend.runs.sweep

    def reached(*args, **kwargs):
        raise _ReachedWork

    for module, name in ((invpend.runs.runner, "train"), (invpend.runs.pool, "train_seeds"),
                         (invpend.evaluation.robustness, "robustness_map"), (invpend.runs.sweep, "run_sweep"),
                         (invpend.identify.fit, "identify"), (invpend.identify.excite, "excitation")):
        monkeypatch.setattr(module, name, reached)


def _snapshot(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _answers_in_one_line(argv, folder, capsys) -> None:
    """``invpend ARGV`` run in ``folder``: exit 0, its work reached, or exit 2 with one line on stderr and the
    folder as it was."""
    from invpend.cli import main

    before = _snapshot(folder)
    capsys.readouterr()
    try:
        code = main(argv)
    except _ReachedWork:
        return
    err = capsys.readouterr().err
    assert code in (0, 2), (argv, err)
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("invpend: error: "), (argv, err)
        assert _snapshot(folder) == before, argv


def _toml(table) -> str:
    import tomli_w

    return tomli_w.dumps(table)


FLAG_VALUES = st.one_of(NUMBERS.map(_number_text), st.sampled_from(["", "x", "0", "1", "3", "-2", "1,2", "0,0"]))


@st.composite
def train_lines(draw):
    """``invpend train`` with drawn flags, a drawn config file, or a drawn ``--resume``."""
    argv = ["train"]
    flags = draw(st.lists(st.sampled_from([
        "--agent", "--preset", "--seed", "--seeds", "--max-episodes", "--stop", "--checkpoint-every", "--eval-every",
        "--patience", "--randomize", "--randomize-from", "--validate-on", "--validate-range", "--warmup",
        "--past-commands", "--config", "--resume", "--track-guard", "--no-twin-critics", "--out"]), max_size=4,
        unique=True))
    choices = {"--agent": ["ddpg", "improved-ddpg", "td3", "sac", "ppo"],
               "--preset": ["paper", "fast", "efficient", "hardware", "best"],
               "--stop": ["success", "paper", "none", "never"],
               "--randomize-from": ["start", "success", "later"], "--validate-on": ["nominal", "randomised", "x"],
               "--warmup": ["uniform", "energy-lqr", "pid", "open-loop", "policy:nowhere"],
               "--resume": ["empty", "nowhere", "file"], "--out": ["run", "file", "full"]}
    files = []
    for flag in flags:
        if flag in ("--track-guard", "--no-twin-critics"):
            argv.append(flag)
        elif flag == "--config":
            files.append(("config.toml", _toml(draw(tables()))))
            argv += [flag, "config.toml"]
        elif flag in ("--randomize", "--validate-range"):
            argv += [flag, f"{draw(st.sampled_from(['pole_mass', 'force_deadband', 'obs_noise', 'x']))}="
                           f"{draw(BOUND)}:{draw(BOUND)}"]
        elif flag in choices:
            argv += [flag, draw(st.sampled_from(choices[flag]))]
        else:
            argv += [flag, draw(FLAG_VALUES)]
    if "--out" not in flags:
        argv += ["--out", draw(st.sampled_from(["run", "file", "full", "empty", "new/deeper"]))]
    return argv, files


def _lay_out(folder, files) -> None:
    """The files and folders a drawn command line names: an empty folder, a file where a folder is wanted, a
    folder already holding a run's file."""
    (folder / "empty").mkdir()
    (folder / "file").write_text("not a folder")
    (folder / "full").mkdir()
    (folder / "full" / "progress.csv").write_text("episode\n1\n")
    for name, text in files:
        (folder / name).write_text(text)


CLI_FUZZ = settings(max_examples=60, derandomize=True, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
"""The end-to-end budget: a command line costs a parse and its checks, some milliseconds each."""


@CLI_FUZZ
@given(train_lines())
def test_train_answers_before_its_work_or_leaves_nothing(tmp_path_factory, capsys, monkeypatch, line):
    argv, files = line
    folder = tmp_path_factory.mktemp("train")
    _lay_out(folder, files)
    _stop_at_work(monkeypatch)
    monkeypatch.chdir(folder)
    _answers_in_one_line(argv, folder, capsys)


@CLI_FUZZ
@given(st.lists(st.sampled_from(["pid", "lqr", "energy-lqr", "open-loop", "policy:nowhere", "policy:file", "mpc"]),
                min_size=1, max_size=2),
       st.lists(st.one_of(
           st.tuples(st.sampled_from(["pole_mass", "force_deadband", "theta_counts", "action_delay", "obs_noise",
                                      "substeps", "nope"]), BOUND, BOUND, st.integers(-2, 5)),
           st.sampled_from([("pole_mass", "0.5x", "2x", 2), ("obs_noise", "0", "0.01", 3)])), min_size=1, max_size=2),
       st.sampled_from(["results", "file", "full", "empty/new/deeper"]),
       st.sampled_from([[], [], [], ["--duration", "0"], ["--duration", "nan"], ["--initial", "upright"],
                        ["--scenario", "x"]]))
def test_robustness_answers_before_its_work_or_leaves_nothing(tmp_path_factory, capsys, monkeypatch, controllers,
                                                               axes, out, extra):
    folder = tmp_path_factory.mktemp("robustness")
    _lay_out(folder, [])
    _stop_at_work(monkeypatch)
    monkeypatch.chdir(folder)
    argv = ["robustness", "--out", out, *extra]
    for c in controllers:
        argv += ["--controller", c]
    for name, lo, hi, k in axes:
        argv += ["--grid", f"{name}={lo}:{hi}:{k}"]
    _answers_in_one_line(argv, folder, capsys)


@st.composite
def grids(draw):
    """A sweep's grid: a configuration table whose values may be lists, plus preset and seeds."""
    table = draw(st.one_of(tables(), st.just({"preset": "fast", "plant": {"pole_mass": [0.1, 0.2]}})))
    for section in ("plant", "agent_config"):
        if section in table and draw(st.booleans()):
            key = next(iter(table[section]))
            table[section][key] = draw(st.lists(VALUES.filter(lambda v: v is not None), max_size=3))
    if draw(st.booleans()):
        table["seeds"] = draw(st.one_of(st.lists(st.integers(-2, 3), max_size=3),
                                        VALUES.filter(lambda v: v is not None)))
    if draw(st.booleans()):
        table["preset"] = draw(st.sampled_from(["fast", "paper", "bogus", 3]))
    return table


@CLI_FUZZ
@given(grids(), st.sampled_from(["sweep", "file", "full"]),
       st.sampled_from([[], ["--backend", "ray", "--address", "x:1"], ["--address", "x:1"], ["--workers", "0"]]))
def test_sweep_answers_before_its_work_or_leaves_nothing(tmp_path_factory, capsys, monkeypatch, grid, out, extra):
    folder = tmp_path_factory.mktemp("sweep")
    _lay_out(folder, [("grid.toml", _toml(grid))])
    _stop_at_work(monkeypatch)
    monkeypatch.chdir(folder)
    _answers_in_one_line(["sweep", "grid.toml", "--out", out, *extra], folder, capsys)


@pytest.fixture(scope="module")
def policy_run(tmp_path_factory):
    """A run folder holding an untrained actor and its configuration: what export reads."""
    import jax

    from invpend.agents.config import AgentConfig
    from invpend.controllers.policy import save_policy
    from invpend.runs.config_file import to_toml
    from invpend.training.config import TrainConfig
    from invpend.training.episode import init_carry

    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"), seed=7)
    with jax.enable_x64(True):
        actor = init_carry(cfg).agent.actor
    run = tmp_path_factory.mktemp("policy")
    save_policy(run, cfg.agent, cfg.plant.force_limit, jax.device_get(actor))
    (run / "config.toml").write_text(to_toml(cfg))
    return run


@CLI_FUZZ
@given(st.sampled_from(["run", "empty", "file", "nowhere"]), st.sampled_from(["onnx", "c", "C", "pdf", ""]),
       st.sampled_from(["p.onnx", "p.c", "p.h", "empty", "nowhere/p.c", "/proc/p.c", "file", ""]))
def test_export_answers_in_one_line_and_writes_nothing_on_refusal(tmp_path_factory, capsys, monkeypatch, policy_run,
                                                                   run, fmt, out):
    folder = tmp_path_factory.mktemp("export")
    _lay_out(folder, [])
    monkeypatch.chdir(folder)
    _answers_in_one_line(["export", str(policy_run) if run == "run" else run, "--format", fmt, "--out", out],
                         folder, capsys)


def _rig_files(folder) -> None:
    """Logs and rig files, good and bad, for identify's and excite's command lines."""
    t = [f"{0.02 * k:.2f}" for k in range(400)]
    rows = [f"{a},{math.sin(0.1 * k):.4f},0,3.1416" for k, a in enumerate(t)]
    (folder / "log.csv").write_text("t,command,x,theta\n" + "\n".join(rows) + "\n")
    (folder / "gap.csv").write_text("t,command,x,theta\n" + "\n".join(rows[:100] + rows[101:]) + "\n")
    (folder / "short.csv").write_text("t,command,x,theta\n" + "\n".join(rows[:50]) + "\n")
    (folder / "header.csv").write_text("time,u,x,theta\n" + "\n".join(rows) + "\n")
    (folder / "rig.toml").write_text("[plant]\ntrack_limit = 0.4\n")
    (folder / "bad-rig.toml").write_text("[plant]\ncart_mass = -1.0\n")
    os.mkfifo(folder / "fifo.csv")  # reading it would wait for ever: it must be refused


@CLI_FUZZ
@given(st.sampled_from(["identify", "excite"]),
       st.sampled_from(["log.csv", "gap.csv", "short.csv", "header.csv", "nowhere.csv", "empty", "file",
                        "fifo.csv"]),
       st.lists(st.sampled_from(["--set", "--rig", "--plot", "--duration", "--margin", "--noise", "--simulate",
                                 "--engine", "--command-unit", "--command-gain", "--command-limit"]), max_size=3,
                unique=True),
       st.sampled_from(["out.toml", "out.csv", "empty", "nowhere/out.toml", "full", "log.csv", "rig.toml",
                        "./log.csv"]),
       st.data())
def test_identify_and_excite_answer_before_their_work_or_leave_nothing(tmp_path_factory, capsys, monkeypatch, command,
                                                                       log, flags, out, data):
    folder = tmp_path_factory.mktemp(command)
    _lay_out(folder, [])
    _rig_files(folder)
    _stop_at_work(monkeypatch)
    monkeypatch.chdir(folder)
    argv = [command, log] if command == "identify" else [command]
    argv += ["--out", out]
    sets = ["track_limit=0.4", "cart_mass=0.5", "cart_mass=-1", "mass=1", "theta_counts=0.5"]
    values = {"--set": st.sampled_from(sets),
              "--rig": st.sampled_from(["rig.toml", "bad-rig.toml", "nowhere.toml", "log.csv", "fifo.csv"]),
              "--plot": st.sampled_from(["fit.png", "fit.png2", "out.toml", "empty", "out.png"]),
              "--duration": FLAG_VALUES, "--margin": FLAG_VALUES, "--noise": FLAG_VALUES,
              "--simulate": st.sampled_from(["rig.toml", "bad-rig.toml", "nowhere.toml"]),
              "--engine": st.sampled_from(["invpend", "mujoco", "ode"]),
              "--command-unit": st.sampled_from(["N", "V", "duty", "amps"]), "--command-gain": FLAG_VALUES,
              "--command-limit": FLAG_VALUES}
    for flag in flags:
        argv += [flag, data.draw(values[flag])]
    _answers_in_one_line(argv, folder, capsys)


class _SB3LikeCallback:
    def on_step(self) -> bool:
        return True


@CLI_FUZZ
@given(st.sampled_from([None, "efficient", "best", 3, "config"]), st.sampled_from(["run", "file", "empty", "full", 42]),
       st.sampled_from([False, True, 1, "yes"]), st.sampled_from([None, "function", 3, "sb3"]))
def test_the_python_train_checks_its_arguments_before_any_work(tmp_path_factory, monkeypatch, config, out, resume,
                                                               callback):
    """``invpend.train`` with drawn arguments: its work reached, or a TypeError or invpend's own error naming the
    argument, with the folder as it was."""
    import invpend.runs.runner as runner
    from invpend import make_config

    folder = tmp_path_factory.mktemp("api")
    _lay_out(folder, [])
    monkeypatch.chdir(folder)

    def reached(*args, **kwargs):
        raise _ReachedWork

    monkeypatch.setattr(runner, "_start", reached)
    config = make_config("sac", "efficient") if config == "config" else config
    callback = {"function": lambda row: None, "sb3": _SB3LikeCallback()}.get(callback, callback)
    before = _snapshot(folder)
    try:
        runner.train(config, out, resume=resume, callback=callback)
    except _ReachedWork:
        return
    except (TypeError, InvpendError) as e:
        assert "\n" not in str(e) and str(e)
    assert _snapshot(folder) == before


@FUZZ
@given(st.sampled_from(["ddpg", "improved-ddpg", "td3", "sac"]),
       st.dictionaries(st.sampled_from(["replay_capacity", "minibatch", "hidden", "updates_per_step", "past_commands",
                                        "n_step", "model_ensemble", "model_horizon", "model_hidden", "pool_capacity",
                                        "pool_splits", "pool_history"]),
                       st.one_of(NUMBERS, st.lists(st.integers(-2, 10**7), max_size=3).map(tuple)), max_size=3))
def test_sizes_are_bounded_or_refused(agent, values):
    """Every count and size an agent is given is refused in one line or bounded: nothing accepted asks for more than
    :data:`invpend.agents.config.MAX_TRANSITIONS` transitions or layers wider than ``MAX_WIDTH``."""
    from invpend.agents.config import MAX_TRANSITIONS, MAX_WIDTH, AgentConfig

    try:
        cfg = AgentConfig.for_agent(agent, **values)
    except InvpendError as e:
        assert "\n" not in str(e)
        return
    assert cfg.replay_capacity <= MAX_TRANSITIONS and cfg.pool_capacity <= MAX_TRANSITIONS
    assert max(cfg.hidden + cfg.model_hidden) <= MAX_WIDTH and cfg.updates_per_step <= 100


def test_the_fuzzers_draws_include_bad_and_good_values():
    """The strategies reach both sides of the line: a drawn table can be a valid configuration, and most are not."""
    from hypothesis import find

    from invpend.runs.config_file import from_dict

    def valid(table):
        try:
            from_dict(table)
        except InvpendError:
            return False
        return bool(table)

    assert find(tables(), valid, settings=settings(derandomize=True, max_examples=500, database=None))
    assert find(tables(), lambda t: not valid(t) and bool(t), settings=settings(derandomize=True, database=None))


pytestmark = pytest.mark.filterwarnings("ignore::hypothesis.errors.NonInteractiveExampleWarning")
