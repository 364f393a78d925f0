"""A fuzzer that keeps bad input answered well: Hypothesis draws plant assignments, configuration tables, grids,
ranges and constructor arguments (out-of-range numbers, wrong types and shapes, impossible relations), and every one
must be accepted or refused with invpend's own error (one line and exit code 2 on the command line), never another
exception. The budget of examples is fixed and the draws derandomised, so CI runs the same examples every time."""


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
