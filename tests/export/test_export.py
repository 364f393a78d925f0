"""invpend export: ONNX and C agree with the JAX actor on 10,000 random states, the C file compiles
without warnings, and the C policy swings up and holds in the plant like the trained policy."""

import ctypes
import math
import shutil
import subprocess

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.agents.ddpg import networks
from invpend.cli import main
from invpend.controllers.base import Controller
from invpend.controllers.policy import load_policy, save_policy
from invpend.envs.task import observation
from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import simulate
from invpend.export import export
from invpend.export.c_source import cost
from invpend.runs.config_file import to_toml
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry

pytestmark = pytest.mark.usefixtures("float64")

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")
FLAGS = ["-Wall", "-Wextra", "-std=c99", "-pedantic", "-Werror", "-O2"]


@pytest.fixture(scope="module")
def untrained(tmp_path_factory):
    """A run folder holding a (randomly initialised) actor, its configuration and the JAX actor."""
    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"), seed=7)
    actor = init_carry(cfg).agent.actor
    run = tmp_path_factory.mktemp("untrained")
    save_policy(run, cfg.agent, cfg.plant.force_limit, jax.device_get(actor))
    (run / "config.toml").write_text(to_toml(cfg))
    return run, cfg, actor


def random_states(n=10_000, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-3.5, -5.0, -2 * math.pi, -15.0]), np.array([3.5, 5.0, 2 * math.pi, 15.0])
    return rng.uniform(lo, hi, size=(n, 4)).astype(np.float32)


def jax_forces(cfg, actor, states):
    nets = networks(cfg.agent_config, cfg.plant.force_limit)
    obs = observation(jnp.asarray(states, jnp.float64))
    return np.asarray(nets.actor.apply(actor, obs))[:, 0] * cfg.plant.force_limit


def compile_c(c_file, tmp_path):
    lib = tmp_path / "libpolicy.so"
    subprocess.run([CC, *FLAGS, "-shared", "-fPIC", str(c_file), "-o", str(lib), "-lm"], check=True,
                   capture_output=True, text=True)
    f = ctypes.CDLL(str(lib)).invpend_policy
    f.argtypes, f.restype = [ctypes.POINTER(ctypes.c_float)], ctypes.c_float
    return lambda s: f(np.ascontiguousarray(s, dtype=np.float32).ctypes.data_as(ctypes.POINTER(ctypes.c_float)))


def test_onnx_matches_the_jax_actor(untrained, tmp_path):
    ort = pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    onnx = pytest.importorskip("onnx")
    run, cfg, actor = untrained
    path = tmp_path / "policy.onnx"
    export(run, "onnx", path)
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    assert model.opset_import[0].version >= 17
    from importlib.metadata import version

    assert model.producer_name == "invpend" and model.producer_version == version("invpend")
    props = {p.key: p.value for p in model.metadata_props}
    assert props["agent"] == "ddpg" and props["preset"] == "paper" and "cart_mass=0.46" in props["plant"]
    states = random_states()
    got = ort.InferenceSession(str(path)).run(None, {"state": states})[0][:, 0]
    assert np.max(np.abs(got - jax_forces(cfg, actor, states))) < 1e-4


@needs_cc
def test_c_matches_the_jax_actor_and_compiles_cleanly(untrained, tmp_path):
    run, cfg, actor = untrained
    written = export(run, "c", tmp_path / "policy.c")
    assert [p.name for p in written] == ["policy.c", "policy.h"]
    text = (tmp_path / "policy.c").read_text()
    assert "malloc" not in text and "#include <math.h>" in text and "static const float" in text
    head = (tmp_path / "policy.h").read_text()
    flash, macs = cost(load_policy(run))
    assert f"{flash} bytes" in head and f"{macs} multiply-adds" in head and "20 ms" in head
    policy = compile_c(tmp_path / "policy.c", tmp_path)
    states = random_states()
    got = np.array([policy(s) for s in states])
    assert np.max(np.abs(got - jax_forces(cfg, actor, states))) < 1e-4


class CPolicy(Controller):
    name = "c-policy"

    def __init__(self, f):
        self.f = f

    def __call__(self, t, state):
        return float(self.f(np.asarray(state, dtype=np.float32)))


@pytest.mark.slow
@pytest.mark.learning
@needs_cc
def test_c_policy_swings_up_and_holds_like_the_trained_one(trained_run, tmp_path):
    result, _ = trained_run
    assert result.stopped_by == "success"
    export(result.out, "c", tmp_path / "policy.c")
    c_run = metrics(simulate(CPolicy(compile_c(tmp_path / "policy.c", tmp_path)), duration=25.0))
    numpy_run = metrics(simulate(load_policy(result.out), duration=25.0))
    assert c_run["balanced"] and not c_run["left_track"] and c_run["swing_up_time"] <= 5.0
    assert c_run["swing_up_time"] == pytest.approx(numpy_run["swing_up_time"], abs=0.1)
    assert c_run["max_abs_x"] == pytest.approx(numpy_run["max_abs_x"], rel=0.05, abs=0.02)


@pytest.mark.slow
@pytest.mark.learning
def test_simulate_runs_an_exported_onnx_policy(trained_run, tmp_path, capsys):
    pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    result, _ = trained_run
    assert main(["export", str(result.out), "--format", "onnx", "--out", str(tmp_path / "p.onnx")]) == 0
    capsys.readouterr()
    assert main(["simulate", "--controller", f"onnx:{tmp_path / 'p.onnx'}", "--duration", "25", "--json"]) == 0
    assert '"balanced": true' in capsys.readouterr().out


@pytest.mark.parametrize("argv,needle", [
    (["export", "/nonexistent-run", "--format", "c", "--out", "x.c"], "no such run folder"),
    (["export", ".", "--format", "c", "--out", "x.c"], "no trained policy"),
    (["export", "RUN", "--format", "pdf", "--out", "x.c"], "unknown export format"),
    (["export", "RUN", "--format", "c", "--out", "/nonexistent-dir/x.c"], "does not exist"),
    (["simulate", "--controller", "onnx:/nonexistent.onnx"], "no ONNX policy"),
    (["export", "RUN", "--format", "c", "--out", "x.h"], "would overwrite it"),
    (["export", "RUN", "--format", "c", "--out", "."], "it is a folder"),
    (["export", "RUN", "--format", "onnx", "--out", "/proc/x.onnx"], "cannot write /proc/x.onnx"),
])
def test_bad_export_input_is_one_line_and_exit_2(untrained, tmp_path, monkeypatch, capsys, argv, needle):
    monkeypatch.chdir(tmp_path)
    argv = [str(untrained[0]) if a == "RUN" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_the_export_says_what_the_suite_found_and_whether_the_guard_is_in_it(tmp_path):
    """A policy file's verdict of the validation suite, and the track guard its run trained with, are stated in the C
    header and the ONNX metadata: the guard trained with is not part of the exported controller, as it was judged."""
    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"), seed=7, track_guard=True)
    run = tmp_path / "run"
    run.mkdir()
    judged = {"episode": 12, "held": 32, "episodes": 32, "controller": True, "score": -0.02}
    save_policy(run, cfg.agent, cfg.plant.force_limit, jax.device_get(init_carry(cfg).agent.actor), judged=judged)
    (run / "config.toml").write_text(to_toml(cfg))
    export(run, "c", tmp_path / "policy.c")
    head = (tmp_path / "policy.h").read_text()
    assert "Judged: a controller: held 32 of the validation suite's 32 starts and pushes (episode 12)." in head
    assert "Track guard: trained with the track guard in its training episodes; not part of this controller" in head
    (run / "config.toml").write_text(to_toml(cfg.replace(track_guard=False)))
    save_policy(run, cfg.agent, cfg.plant.force_limit, jax.device_get(init_carry(cfg).agent.actor))
    export(run, "c", tmp_path / "bare.c")
    head = (tmp_path / "bare.h").read_text()
    assert "Judged: not judged by the validation suite." in head and "Track guard: none in training" in head
    onnx = pytest.importorskip("onnx", reason="the 'export' extra is not installed")
    save_policy(run, cfg.agent, cfg.plant.force_limit, jax.device_get(init_carry(cfg).agent.actor), judged=judged)
    export(run, "onnx", tmp_path / "policy.onnx")
    props = {p.key: p.value for p in onnx.load(str(tmp_path / "policy.onnx")).metadata_props}
    assert props["judged"].startswith("a controller: held 32") and props["track_guard"].startswith("none in training")


def test_a_policy_behind_the_guard_exports_with_it(tmp_path):
    """A policy that acts behind the track guard (``policy_guard``) exports as one: the C function and the ONNX graph
    give the policy file's guarded force on states of a short rail, where the guard acts on many of them."""
    from invpend.envs.guard import guard_record
    from invpend.rig.params import PlantParams

    rail = PlantParams(track_limit=0.4)
    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"), seed=7, track_guard=True,
                      policy_guard=True, plant=rail)
    run = tmp_path / "run"
    run.mkdir()
    save_policy(run, cfg.agent, rail.force_limit, jax.device_get(init_carry(cfg).agent.actor),
                guard=guard_record(rail))
    (run / "config.toml").write_text(to_toml(cfg))
    policy = load_policy(run)
    rng = np.random.default_rng(1)
    states = np.column_stack([rng.uniform(-0.4, 0.4, 2000), rng.uniform(-3, 3, 2000), rng.uniform(-3, 3, 2000),
                              rng.uniform(-5, 5, 2000)]).astype(np.float32)
    want = np.array([policy(0.0, s) for s in states])
    policy._guarded = None
    assert np.mean(want != np.array([policy(0.0, s) for s in states])) > 0.05  # the guard acts on these states
    export(run, "c", tmp_path / "policy.c")
    assert "Track guard: part of this controller" in (tmp_path / "policy.h").read_text()
    if CC:
        c_policy = compile_c(tmp_path / "policy.c", tmp_path)
        assert np.max(np.abs(np.array([c_policy(s) for s in states]) - want)) < 1e-3
    ort = pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    export(run, "onnx", tmp_path / "policy.onnx")
    got = ort.InferenceSession(str(tmp_path / "policy.onnx")).run(None, {"state": states})[0][:, 0]
    assert np.max(np.abs(got - want)) < 1e-3


def _api(library):
    lib = ctypes.CDLL(str(library))
    lib.invpend_step.restype = ctypes.c_float
    lib.invpend_step.argtypes = [ctypes.c_void_p, ctypes.c_float, ctypes.c_float]
    lib.invpend_fault.argtypes = [ctypes.c_void_p]
    memory = ctypes.create_string_buffer(4096)
    lib.invpend_init(memory)
    return lib, memory


class APIPolicy(Controller):
    """A policy through the controllers' C API: positions in, the command out (newtons here)."""

    name = "c-api-policy"

    def __init__(self, library):
        self.lib, self.memory = _api(library)

    def reset(self):
        self.lib.invpend_init(self.memory)

    def __call__(self, t, state):
        return self.lib.invpend_step(self.memory, float(state[0]), float(state[2]))


@needs_cc
def test_a_policy_behind_the_controllers_api_agrees_with_python_step_by_step(untrained, tmp_path):
    from invpend.deploy.supervisor import Supervisor
    from invpend.rig.rigfile import CommandScale

    run, cfg, _ = untrained
    export(run, "c", tmp_path / "policy.c")
    assert "float invpend_step(invpend_t *c, float x, float theta);" in (tmp_path / "policy.h").read_text()
    c = APIPolicy(compile_c_library(tmp_path / "policy.c", tmp_path))
    trajectory = simulate(c, cfg.plant, duration=5.0, estimate=True)
    python = load_policy(run)
    supervisor = Supervisor(cfg.plant, CommandScale())
    c.reset()
    previous, worst = None, 0.0
    for x, _, theta, _ in trajectory.states[:-1]:
        now = np.array([x, theta])
        rates = np.zeros(2) if previous is None else (now - previous) / cfg.plant.control_period
        previous = now
        state = np.array([x, rates[0], theta, rates[1]])
        expected = float(supervisor.limited(python(0.0, state), state, np))
        worst = max(worst, abs(c(0.0, np.array([x, 0.0, theta, 0.0])) - expected))
    assert worst < 1e-3 * cfg.plant.force_limit, worst


@pytest.mark.slow
@pytest.mark.learning
@needs_cc
def test_a_trained_policy_through_the_controllers_api_swings_up_and_holds(trained_run, tmp_path):
    result, _ = trained_run
    export(result.out, "c", tmp_path / "policy.c")
    run = metrics(simulate(APIPolicy(compile_c_library(tmp_path / "policy.c", tmp_path)), duration=25.0,
                           estimate=True))
    assert run["balanced"] and not run["left_track"]


def test_a_policy_exported_for_a_rig_of_another_period_is_refused_in_one_line(untrained, tmp_path, capsys):
    from invpend.rig.params import PlantParams
    from invpend.rig.rigfile import RigFile, write_rig

    run, _, _ = untrained
    rig = tmp_path / "rig.toml"
    write_rig(rig, RigFile(PlantParams(control_period=0.01)))
    assert main(["export", str(run), "--rig", str(rig), "--format", "c", "--out", str(tmp_path / "p.c")]) == 2
    assert "the policy runs at 20 ms, the rig file" in capsys.readouterr().err


def compile_c_library(c_file, tmp_path):
    library = tmp_path / f"lib{c_file.stem}-api.so"
    subprocess.run([CC, *FLAGS, "-shared", "-fPIC", str(c_file), "-o", str(library), "-lm"], check=True,
                   capture_output=True, text=True)
    return library


@needs_cc
def test_a_run_whose_path_holds_a_comments_end_still_exports_c_that_compiles(untrained, tmp_path):
    run, _, _ = untrained
    odd = tmp_path / "odd *" / " run"  # the path holds "*/"
    shutil.copytree(run, odd)
    export(odd, "c", tmp_path / "policy.c")
    assert "*/ run" not in (tmp_path / "policy.h").read_text()
    compile_c_library(tmp_path / "policy.c", tmp_path)
