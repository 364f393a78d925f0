import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from invpend.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_writes_csv_plot_and_json(tmp_path, capsys):
    out, png = tmp_path / "traj.csv", tmp_path / "traj.png"
    code, stdout, _ = run(capsys, "simulate", "--controller", "pid", "--scenario", "pulse", "--out", str(out),
                          "--plot", str(png), "--json", "--duration", "6")
    assert code == 0
    record = json.loads(stdout)
    assert record["balanced"] is True and record["initial"] == "upright"
    with open(out) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "x", "x_dot", "theta", "theta_dot", "force", "disturbance"]
    assert len(rows) == 1 + 301 and float(rows[1][0]) == 0.0
    assert png.stat().st_size > 10_000


def test_simulate_judges_a_controller_on_the_validation_suite(capsys):
    code, stdout, _ = run(capsys, "simulate", "--controller", "energy-lqr", "--suite", "--json")
    record = json.loads(stdout)
    assert code == 0 and record["held"] == record["episodes"] == 32 and record["is_controller"]
    assert record["by_start"]["near upright"] == {"held": 10, "episodes": 10} and record["not_held"] == []
    code, stdout, _ = run(capsys, "simulate", "--controller", "lqr", "--suite")
    assert code == 0 and "not a controller" in stdout and "near upright 10/10" in stdout
    assert "not held: near hanging" in stdout
    code, _, err = run(capsys, "simulate", "--suite", "--scenario", "pulse")
    assert code == 2 and err.count("\n") == 1 and "drop --scenario" in err


def test_simulate_table_and_set(capsys):
    code, stdout, _ = run(capsys, "simulate", "--controller", "energy-lqr", "--set", "cart_mass=0.5", "--duration", "5")
    assert code == 0 and "swing_up_time" in stdout


def test_a_robustness_map_point_is_reproduced_by_simulate(capsys):
    """``--set`` changes the simulated plant only; the controller keeps the model it was designed for, as in the
    maps. ``--model`` designs it for another."""
    from invpend.evaluation.robustness import parse_axis, robustness_map

    m = robustness_map("lqr", [parse_axis("pole_mass=0.2:0.6:2")])
    on_map = float(m.results["settled_max_abs_theta"][1])

    def settled(*extra):
        code, stdout, _ = run(capsys, "simulate", "--controller", "lqr", "--set", "pole_mass=0.6", "--initial",
                              "tilted", "--scenario", "pulse", "--json", *extra)
        assert code == 0
        return json.loads(stdout)["settled_max_abs_theta"]

    assert settled() == pytest.approx(on_map, rel=1e-9)
    assert settled("--model", "pole_mass=0.6") != pytest.approx(on_map, rel=1e-3)


def test_open_loop_from_forces_file(tmp_path, capsys):
    forces = tmp_path / "f.csv"
    forces.write_text("force\n" + "\n".join(["1.0"] * 50) + "\n")
    out = tmp_path / "o.csv"
    code, _, _ = run(capsys, "simulate", "--controller", "open-loop", "--forces", str(forces), "--out", str(out),
                     "--json")
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert code == 0 and len(data) == 51 and data["x"][-1] > 0


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--controller", "bogus"], "unknown controller"),
    (["simulate", "--scenario", "storm"], "invalid choice"),
    (["simulate", "--set", "cart_mass=-2"], "cart_mass"),
    (["simulate", "--set", "nonsense"], "NAME=VALUE"),
    (["simulate", "--set", "wheel=1"], "unknown plant parameter"),
    (["simulate", "--set", "actuator_lag=-0.02"], "actuator_lag must not be negative"),
    (["simulate", "--set", "force_deadband=16"], "below force_limit"),
    (["simulate", "--set", "coulomb_friction=nan"], "coulomb_friction must be finite"),
    (["simulate", "--duration", "-1"], "positive"),
    (["simulate", "--duration", "nan"], "positive"),
    (["simulate", "--seed", "x"], "whole number"),
    (["simulate", "--controller", "open-loop"], "--forces"),
    (["simulate", "--controller", "open-loop", "--forces", "/nonexistent.csv"], "does not exist"),
    (["simulate", "--out", "/nonexistent-dir/t.csv"], "does not exist"),
    (["simulate", "--plot", "/"], "directory"),
    (["frobnicate"], "invalid choice"),
    ([], "required"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("content,needle", [
    ("speed\n1\n", "no 'force' column"),
    ("force\n1\nabc\n", "line 3"),
    ("force\n1\nnan\n", "finite"),
    ("force\n", "no rows"),
])
def test_bad_forces_files(tmp_path, capsys, content, needle):
    f = tmp_path / "f.csv"
    f.write_text(content)
    code, _, err = run(capsys, "simulate", "--controller", "open-loop", "--forces", str(f))
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_binary_forces_file(tmp_path, capsys):
    f = tmp_path / "f.csv"
    f.write_bytes(b"\xff\xfe\x00\x01force")
    code, _, err = run(capsys, "simulate", "--controller", "open-loop", "--forces", str(f))
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_console_script_entry_point():
    proc = subprocess.run([sys.executable, "-m", "invpend", "simulate", "--controller", "nope"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("invpend: error:")


def test_import_is_light():
    from fresh_process import loads_jax

    assert not loads_jax("import invpend")


def test_parsing_needs_no_jax():
    """A bad flag or --help answers without importing JAX (the reason the CLI imports the library lazily)."""
    from fresh_process import loads_jax

    assert not loads_jax("from invpend.cli import build_parser; build_parser().parse_args(['simulate'])")


@pytest.mark.parametrize("controller", ["pid", "lqr", "energy-lqr"])
def test_simulating_a_classical_controller_needs_no_jax(controller, tmp_path):
    """A classical controller's simulation runs its law in numpy on the float rig: it compiles nothing, and its
    table and CSV are those of a run (the numbers themselves are checked against the compiled loops in
    tests/evaluation/test_robustness.py)."""
    from fresh_process import loads_jax

    out = tmp_path / "run.csv"
    assert not loads_jax(f"from invpend.cli import main; assert main(['simulate', '--controller', '{controller}', "
                         f"'--scenario', 'pulse', '--out', r'{out}', '--json']) == 0")
    assert out.read_text().startswith("t,x,x_dot,theta,theta_dot,force,disturbance")


def test_a_bug_keeps_its_traceback(monkeypatch):
    """Only errors a user can cause become exit code 2; anything else propagates."""
    import invpend.cli.simulate as simulate

    def broken(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(simulate, "cmd_simulate", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["simulate"])


def test_version_is_the_installed_package_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"invpend {version('invpend')}"


def test_every_option_of_every_command_has_help():
    import argparse

    from invpend.cli import build_parser

    commands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    bare = [f"{name} {o.option_strings or o.dest}" for name, parser in commands.items() for o in parser._actions
            if not o.help]
    assert not bare


def test_tables_are_whole_on_a_pipe(capsys, tmp_path):
    """Written to a pipe or a file, a table is as wide as it needs, not cut to 80 columns."""
    from invpend.cli.train import _print_summary
    from invpend.runs.runner import RunResult
    from invpend.runs.stopping import RunStatus

    folder = tmp_path / ("a-run-folder-with-a-long-name-" * 4)
    _print_summary({3: RunResult(folder, [], RunStatus.MAX_EPISODES)})
    out = capsys.readouterr().out
    assert str(folder) in out and "first behavioural success" in out and "…" not in out
