"""Encoders and the velocity estimate: what a controller on a rig knows, in every closed loop, and in the export."""

import csv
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
from invpend.envs.task import initial_state, observation
from invpend.evaluation.robustness import parse_axis, robustness_map
from invpend.evaluation.simulate import simulate
from invpend.export import export
from invpend.rig.params import CONTROL_PERIOD, ParameterError, PlantParams
from invpend.rig.plant import constants
from invpend.rig.sensing import estimated_state, read_positions, uses_encoders
from invpend.runs.config_file import to_toml
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry

pytestmark = pytest.mark.usefixtures("float64")


def test_encoders_read_the_nearest_count_and_are_exact_by_default():
    state = jnp.array([0.123456, 9.0, 1.0, -9.0])
    exact = read_positions(state, constants(PlantParams()))
    np.testing.assert_array_equal(exact, [0.123456, 1.0])
    coarse = read_positions(state, constants(PlantParams(x_resolution=1e-3, theta_counts=1000)))
    np.testing.assert_allclose(coarse, [0.123, 159 * 2 * math.pi / 1000])  # 1 rad is 159.15 counts
    assert not PlantParams().has_encoders and PlantParams(theta_counts=4096).has_encoders


def test_the_estimate_is_the_backward_difference_of_the_readings():
    est = estimated_state(jnp.array([0.10, 3.00]), jnp.array([0.11, 2.98]))
    np.testing.assert_allclose(est, [0.11, 0.01 / CONTROL_PERIOD, 2.98, -0.02 / CONTROL_PERIOD])


@pytest.mark.parametrize("field,value,needle", [
    ("theta_counts", 0, "theta_counts must be positive"), ("theta_counts", -5, "theta_counts must be positive"),
    ("x_resolution", -1e-4, "x_resolution must not be negative"), ("x_resolution", math.inf, "finite"),
])
def test_bad_encoders_name_the_field(field, value, needle):
    with pytest.raises(ParameterError, match=needle):
        PlantParams(**{field: value})


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--set", "theta_counts=0"], "theta_counts must be positive"),
    (["robustness", "--controller", "lqr", "--grid", "theta_counts=0:100:3", "--out", "{tmp}"], "theta_counts"),
])
def test_bad_encoders_are_one_line_and_exit_2(tmp_path, capsys, argv, needle):
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


class Recorder(Controller):
    name = "recorder"

    def __init__(self):
        self.seen = []

    def __call__(self, t, state):
        self.seen.append(np.array(state))
        return 3.0 if t < 0.3 else 0.0


def test_simulate_gives_every_controller_the_readings_and_their_differences():
    params = PlantParams(x_resolution=1e-3, theta_counts=512)
    rec = Recorder()
    traj = simulate(rec, params, initial_state=initial_state("hanging"), duration=1.0)
    seen = np.array(rec.seen)
    c = constants(params)
    readings = np.array([read_positions(s, c) for s in traj.states[:-1]])
    np.testing.assert_allclose(seen[:, [0, 2]], readings)
    np.testing.assert_allclose(seen[1:, 1], np.diff(readings[:, 0]) / CONTROL_PERIOD)
    assert seen[0, 1] == 0.0 and np.all(np.abs(seen[:, 0] / 1e-3 - np.round(seen[:, 0] / 1e-3)) < 1e-9)
    assert not np.allclose(seen[:, 1], traj.states[:-1, 1])  # not the true velocity
    assert uses_encoders(PlantParams(), ["theta_counts"]) and not uses_encoders(PlantParams(), ["pole_mass"])


def test_maps_with_encoders_estimate_for_every_controller_and_a_coarse_encoder_is_not_held(tmp_path):
    for controller in ("lqr", "energy-lqr"):
        m = robustness_map(controller, [parse_axis("theta_counts=16:4096:2")])
        assert m.velocities == "estimated" and "estimated" in m.excitation
        assert m.results["held"].tolist() == [False, True], controller
    assert robustness_map("lqr", [parse_axis("pole_mass=0.1:0.3:2")]).velocities == "state"
    assert main(["robustness", "--controller", "pid", "--grid", "x_resolution=0:1e-3:2", "--out", str(tmp_path)]) == 0
    with open(tmp_path / "robustness.csv") as f:
        assert {r["velocities"] for r in csv.DictReader(f)} == {"estimated"}


@pytest.fixture(scope="module")
def estimating_run(tmp_path_factory):
    """A run folder with an (untrained) actor saved as one trained on estimated velocities."""
    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"), seed=3,
                      randomize=("theta_counts=1024:4096",))
    assert cfg.estimates_velocities
    actor = init_carry(cfg).agent.actor
    run = tmp_path_factory.mktemp("estimating")
    save_policy(run, cfg.agent, cfg.plant.force_limit, jax.device_get(actor), estimates_velocities=True)
    (run / "config.toml").write_text(to_toml(cfg))
    return run, cfg, actor


def _readings(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    now = rng.uniform([-3, -2 * math.pi], [3, 2 * math.pi], (n, 2)).astype(np.float32)
    past = (now + rng.normal(0, [0.05, 0.2], (n, 2))).astype(np.float32)
    return now, past


def _expected(cfg, actor, now, past):
    states = np.stack([estimated_state(jnp.asarray(p, float), jnp.asarray(q, float))
                       for p, q in zip(past, now, strict=True)])
    nets = networks(cfg.agent_config, cfg.plant.force_limit)
    return np.asarray(nets.actor.apply(actor, observation(jnp.asarray(states))))[:, 0] * cfg.plant.force_limit


def test_the_policy_file_records_the_estimate(estimating_run):
    run, _, _ = estimating_run
    assert load_policy(run).estimates_velocities and not PolicyFree().estimates_velocities


class PolicyFree(Controller):
    estimates_velocities = False


def test_onnx_of_an_estimating_policy_takes_the_encoders_readings(estimating_run, tmp_path):
    ort = pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    run, cfg, actor = estimating_run
    export(run, "onnx", tmp_path / "p.onnx")
    session = ort.InferenceSession(str(tmp_path / "p.onnx"))
    assert [i.name for i in session.get_inputs()] == ["positions", "past_positions"]
    now, past = _readings()
    got = session.run(None, {"positions": now, "past_positions": past})[0][:, 0]
    assert np.max(np.abs(got - _expected(cfg, actor, now, past))) < 2e-3  # float32 differences over 20 ms


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_c_of_an_estimating_policy_takes_the_readings_and_keeps_the_last(estimating_run, tmp_path):
    run, cfg, actor = estimating_run
    export(run, "c", tmp_path / "policy.c")
    assert "const float positions[2], float past_positions[2]" in (tmp_path / "policy.h").read_text()
    lib = tmp_path / "libp.so"
    subprocess.run([shutil.which("cc"), "-Wall", "-Wextra", "-std=c99", "-pedantic", "-Werror", "-O2", "-shared",
                    "-fPIC", str(tmp_path / "policy.c"), "-o", str(lib), "-lm"], check=True, capture_output=True)
    f = ctypes.CDLL(str(lib)).invpend_policy
    ptr = ctypes.POINTER(ctypes.c_float)
    f.argtypes, f.restype = [ptr, ptr], ctypes.c_float
    now, past = _readings(300)
    got = []
    for p, q in zip(now, past, strict=True):
        keep = np.array(q, np.float32)  # a copy: the function writes into it
        got.append(f(np.ascontiguousarray(p, np.float32).ctypes.data_as(ptr), keep.ctypes.data_as(ptr)))
        np.testing.assert_array_equal(keep, p)  # the reading is kept for the next call
    assert np.max(np.abs(np.array(got) - _expected(cfg, actor, now, past))) < 2e-3


def test_an_exported_estimating_policy_runs_like_the_trained_one(estimating_run, tmp_path):
    pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    from invpend.controllers.onnx_policy import OnnxController

    run, _, _ = estimating_run
    export(run, "onnx", tmp_path / "p.onnx")
    params = PlantParams(theta_counts=2048, x_resolution=1e-4)
    ours = simulate(load_policy(run), params, duration=3.0)
    theirs = simulate(OnnxController(tmp_path / "p.onnx"), params, duration=3.0)
    assert np.max(np.abs(ours.states - theirs.states)) < 1e-3
