"""Every classical controller exported as C for a rig: compiled with warnings as errors, loaded through ctypes, it
computes what its Python twin (the law, then the supervisor of ``invpend run``) computes, step by step within
float32 rounding, and holds the rig in closed loop, in the rig's command unit."""

import ctypes
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from invpend.cli import main
from invpend.controllers.base import Controller
from invpend.controllers.registry import default_initial
from invpend.envs.task import initial_state, wrap_angle
from invpend.evaluation.simulate import simulate
from invpend.export.controller_c import python_step
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, load_rig, write_rig

CC = shutil.which("cc") or "cc"
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
REAL_FIT = Path(__file__).resolve().parents[1] / "data" / "sensorsini-fit.toml"
CONTROLLERS = ("pid", "lqr", "lqrd", "energy-lqr", "energy-lqrd")


class Exported(Controller):
    """The compiled controller driving invpend's rig: it reads the encoders' positions only, and commands in the
    rig's unit (times the gain: the force the rig's amplifier gives)."""

    name = "exported"

    def __init__(self, library: Path, gain: float):
        self.lib = ctypes.CDLL(str(library))
        self.lib.invpend_step.restype = ctypes.c_float
        self.lib.invpend_step.argtypes = [ctypes.c_void_p, ctypes.c_float, ctypes.c_float]
        self.lib.invpend_fault.argtypes = [ctypes.c_void_p]
        self.memory = ctypes.create_string_buffer(4096)
        self.gain = gain
        self.reset()

    def reset(self):
        self.lib.invpend_init(self.memory)

    def command(self, x, theta):
        return self.lib.invpend_step(self.memory, x, theta)

    def fault(self):
        return self.lib.invpend_fault(self.memory)

    def __call__(self, t, state):
        return self.gain * self.command(float(state[0]), float(state[2]))


class Twin(Controller):
    """The same computation in Python: the estimator, the law, the supervisor (float64)."""

    name = "twin"

    def __init__(self, name, rig):
        self.step, self.initial = python_step(name, rig)
        self.gain = rig.command.gain
        self.reset()

    def reset(self):
        self.memory = self.initial

    def __call__(self, t, state):
        self.memory, command = self.step(self.memory, np.asarray(state, float))
        return self.gain * float(command)


def export(tmp_path, name, rig_path) -> Path:
    out = tmp_path / f"{name}.c"
    assert main(["export", "--controller", name, "--rig", str(rig_path), "--format", "c", "--out", str(out)]) == 0
    library = tmp_path / f"lib{name}.so"
    done = subprocess.run([CC, *FLAGS, "-shared", "-fPIC", str(out), "-o", str(library), "-lm"], capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    return library


def _rigs(tmp_path):
    paper = tmp_path / "paper.toml"
    write_rig(paper, RigFile(PlantParams()))
    return {"paper": paper, "real-fit": REAL_FIT}


def _start(name):
    start = initial_state(default_initial(name))
    return start + (np.array([0.0, 0.0, 0.1, 0.0]) if default_initial(name) == "upright" else 0.0)


def _held(trajectory, rig):
    theta = wrap_angle(trajectory.states[:, 2])
    return bool(np.max(np.abs(theta[-int(2 / rig.plant.control_period):])) < 0.2
                and np.max(np.abs(trajectory.states[:, 0])) < rig.plant.track_limit)


@pytest.mark.slow
@pytest.mark.parametrize("rig_name", ["paper", "real-fit"])
@pytest.mark.parametrize("name", CONTROLLERS)
def test_the_exported_controller_agrees_with_python_step_by_step_and_holds_the_rig(tmp_path, name, rig_name):
    path = _rigs(tmp_path)[rig_name]
    rig = load_rig(path)
    exported = Exported(export(tmp_path, name, path), rig.command.gain)
    run = simulate(exported, rig.plant, initial_state=_start(name), duration=25.0, estimate=True)
    twin = Twin(name, rig)
    python_run = simulate(twin, rig.plant, initial_state=_start(name), duration=25.0, estimate=True)
    # step by step on the C's own run: the same readings, the same commands within float32's rounding
    exported.reset()
    twin.reset()
    period = rig.plant.control_period
    previous = None
    worst = 0.0
    for x, _, theta, _ in run.states[:-1]:
        now = np.array([x, theta])
        rates = np.zeros(2) if previous is None else (now - previous) * (1.0 / period)
        previous = now
        c = exported.command(float(np.float32(x)), float(np.float32(theta)))
        p = twin(0.0, np.array([x, rates[0], theta, rates[1]])) / rig.command.gain
        worst = max(worst, abs(c - p))
    assert worst <= 2e-5 * rig.command.limit(rig.plant) * 10, worst  # float32's rounding through the law's steps
    held = _held(run, rig)
    assert held == _held(python_run, rig)
    # the paper's PID, tuned on the paper's plant, holds neither the real rig's fit in Python nor in C
    assert held == (not (name == "pid" and rig_name == "real-fit"))


def test_a_nan_or_a_cart_off_the_rail_commands_zero_and_latches_a_fault(tmp_path):
    path = _rigs(tmp_path)["paper"]
    c = Exported(export(tmp_path, "lqr", path), 1.0)
    assert c.command(0.0, 0.1) != 0.0 and c.fault() == 0
    assert c.command(math.nan, 0.1) == 0.0 and c.fault() == 1
    assert c.command(0.0, 0.1) == 0.0 and c.fault() == 1  # latched until init
    c.reset()
    assert c.command(3.6, 0.1) == 0.0 and c.fault() == 2
    c.reset()
    assert c.command(0.0, 0.1) != 0.0 and c.fault() == 0


def test_the_generated_file_is_the_same_for_the_same_inputs_and_its_header_says_the_rig(tmp_path):
    (tmp_path / "odd *").mkdir()
    rig = tmp_path / "odd *" / " name.toml"  # its path holds "*/", which would end the header's comment
    write_rig(rig, RigFile(PlantParams(track_limit=0.4)))
    outs = []
    for i in range(2):
        (tmp_path / str(i)).mkdir()
        out = tmp_path / str(i) / "lqrd.c"
        assert main(["export", "--controller", "lqrd", "--rig", str(rig), "--format", "c", "--out", str(out)]) == 0
        outs.append(out)
    assert outs[0].read_bytes() == outs[1].read_bytes()
    assert outs[0].with_suffix(".h").read_bytes() == outs[1].with_suffix(".h").read_bytes()
    header = outs[0].with_suffix(".h").read_text()
    assert "odd * / name.toml" in header and "#define INVPEND_COMMAND_UNIT \"N\"" in header
    assert "*/ name" not in header


@pytest.mark.parametrize(("argv", "needle"), [
    (["export", "--controller", "lqr", "--format", "c", "--out", "x.c"], "give --rig"),
    (["export", "--controller", "open-loop", "--rig", "RIG", "--format", "c", "--out", "x.c"],
     "the controllers with a law to export are"),
    (["export", "--controller", "policy:/nonexistent-run", "--format", "c", "--out", "x.c"], "no such run folder"),
    (["export", "--controller", "lqr", "--rig", "RIG", "--format", "onnx", "--out", "x.onnx"], "exports as C"),
    (["export", "--controller", "lqr", "--rig", "RIG", "--format", "c", "--out", "x.onnx"], "name it .c"),
    (["export", "RUN", "--controller", "lqr", "--rig", "RIG", "--format", "c", "--out", "x.c"], "one of them"),
])
def test_careless_exports_are_refused_in_one_line(tmp_path, capsys, argv, needle):
    rig = tmp_path / "rig.toml"
    write_rig(rig, RigFile(PlantParams()))
    argv = [str(rig) if a == "RIG" else str(tmp_path) if a == "RUN" else
            str(tmp_path / a) if a.endswith((".c", ".onnx")) else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
