"""An agent that observes its own last commands (``past_commands``): what it sees in training, the policy
file, the numpy reference against the JAX law, and the exported ONNX graph and C function carrying the
commands as the trained agent did."""

import ctypes
import json
import shutil
import subprocess

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.controllers.policy import load_policy, save_policy
from invpend.envs.task import TaskConfig, agent_observation, observation, remember
from invpend.errors import PolicyError
from invpend.evaluation.simulate import simulate
from invpend.export import export
from invpend.runs.config_file import to_toml
from invpend.training.config import TrainConfig
from invpend.training.episode import actor_law, init_carry, make_episode_fn, no_commands

pytestmark = pytest.mark.usefixtures("float64")

K = 2
CFG = TrainConfig(seed=3, task=TaskConfig(duration=1.2),
                  agent_config=AgentConfig.for_agent("improved-ddpg", replay_capacity=5000, pool_capacity=600,
                                                     past_commands=K))


def test_agent_observation_appends_the_commands_newest_first():
    s = jnp.array([0.1, -0.2, 3.0, 0.5])
    commands = remember(remember(jnp.zeros(K, jnp.float32), 0.25), -0.5)
    assert np.asarray(commands).tolist() == [-0.5, 0.25]
    assert np.asarray(remember(commands, 1.0)).tolist() == [1.0, -0.5]  # the oldest drops out
    obs = agent_observation(s, commands)
    assert obs.shape == (5 + K,) and np.asarray(obs[5:]).tolist() == [-0.5, 0.25]
    np.testing.assert_array_equal(obs[:5], observation(s))
    # without commands the observation is the paper's, unchanged
    np.testing.assert_array_equal(agent_observation(s, jnp.zeros(0, jnp.float32)), observation(s))


@pytest.mark.slow
def test_training_observations_carry_the_actions_taken():
    carry, stats = jax.jit(make_episode_fn(CFG))(init_carry(CFG))
    n = int(stats.length)
    data = jax.device_get(carry.replay.data)
    obs, action, next_obs = data.obs[:n], data.action[:n, 0], data.next_obs[:n]
    assert obs.shape[1] == 5 + K and n > 3
    np.testing.assert_array_equal(obs[0, 5:], [0.0, 0.0])  # nothing commanded before the first step
    np.testing.assert_array_equal(obs[1:, 5], action[:-1])  # the last command, exploration noise included
    np.testing.assert_array_equal(obs[2:, 6], action[:-2])
    np.testing.assert_array_equal(next_obs[:-1], obs[1:])


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    actor = jax.device_get(init_carry(CFG).agent.actor)
    run = tmp_path_factory.mktemp("past-commands")
    save_policy(run, CFG.agent, CFG.plant.force_limit, actor, past_commands=K)
    (run / "config.toml").write_text(to_toml(CFG))
    return run, actor


def _jax_forces(actor, states):
    from invpend.agents.interface import policy_network

    law = jax.jit(actor_law(policy_network(CFG.agent_config), actor, CFG.plant.force_limit))
    memory, out = no_commands(CFG), []
    for s in states:
        memory, f = law(memory, jnp.asarray(s, jnp.float64))
        out.append(float(f))
    return np.array(out)


def test_the_policy_file_runs_as_trained(run_folder):
    run, actor = run_folder
    meta = json.loads((run / "policy.json").read_text())
    assert meta["past_commands"] == K and meta["observation"][-K:] == ["command[t-1]", "command[t-2]"]
    policy = load_policy(run)
    traj = simulate(policy, duration=2.0)  # the numpy reference, carrying its commands step by step
    states = traj.states[:-1]
    np.testing.assert_allclose(traj.force[:-1], _jax_forces(actor, states), atol=1e-4)
    law = jax.jit(policy.law())  # and its JAX law, as the robustness maps run it
    memory, forces = policy.initial_memory(), []
    for s in states:
        memory, f = law(memory, jnp.asarray(s))
        forces.append(float(f))
    np.testing.assert_allclose(forces, traj.force[:-1], atol=1e-4)
    policy.reset()  # a new run starts with no commands remembered
    assert policy(0.0, states[0]) == pytest.approx(traj.force[0], abs=1e-6)


def test_a_policy_whose_layers_do_not_match_its_commands_is_refused(run_folder, tmp_path):
    run, _ = run_folder
    for name in ("policy.npz", "policy.json"):
        shutil.copy(run / name, tmp_path / name)
    meta = json.loads((tmp_path / "policy.json").read_text())
    meta["past_commands"] = 0
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyError, match="past_commands"):
        load_policy(tmp_path)


def test_onnx_takes_the_past_forces(run_folder, tmp_path):
    pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    from invpend.controllers.onnx_policy import OnnxController

    run, actor = run_folder
    export(run, "onnx", tmp_path / "p.onnx")
    onnx_policy = OnnxController(tmp_path / "p.onnx")
    traj = simulate(load_policy(run), duration=2.0)
    onnx_policy.reset()
    got = [onnx_policy(t, s) for t, s in zip(traj.t[:-1], traj.states[:-1], strict=True)]
    np.testing.assert_allclose(got, traj.force[:-1], atol=1e-4)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_c_updates_the_callers_past_forces(run_folder, tmp_path):
    run, _ = run_folder
    export(run, "c", tmp_path / "policy.c")
    assert "float past_forces[INVPEND_POLICY_PAST_COMMANDS]" in (tmp_path / "policy.h").read_text()
    lib = tmp_path / "libpolicy.so"
    subprocess.run(["cc", "-Wall", "-Wextra", "-std=c99", "-pedantic", "-Werror", "-O2", "-shared", "-fPIC",
                    str(tmp_path / "policy.c"), "-o", str(lib), "-lm"], check=True, capture_output=True, text=True)
    f = ctypes.CDLL(str(lib)).invpend_policy
    f.argtypes, f.restype = [ctypes.POINTER(ctypes.c_float)] * 2, ctypes.c_float
    traj = simulate(load_policy(run), duration=2.0)
    past = np.zeros(K, np.float32)
    got = []
    for s in traj.states[:-1]:
        state = np.ascontiguousarray(s, dtype=np.float32)
        got.append(f(state.ctypes.data_as(ctypes.POINTER(ctypes.c_float)),
                     past.ctypes.data_as(ctypes.POINTER(ctypes.c_float))))
    np.testing.assert_allclose(got, traj.force[:-1], atol=1e-4)
    np.testing.assert_allclose(past, got[-1:-K - 1:-1], atol=1e-6)  # shifted in, newest first


def test_a_count_that_is_not_a_whole_number_is_refused():
    from invpend.errors import InvalidValue

    for bad in (1.5, -1, True):
        with pytest.raises(InvalidValue, match="past_commands"):
            AgentConfig(past_commands=bad)


@pytest.mark.slow
@pytest.mark.learning
def test_a_randomised_agent_that_observes_its_commands_learns(tmp_path):
    """Fast preset, the report's randomised agent (every range of the robustness grids, its last 2 commands
    observed, validated on drawn plants) with the track's ends guarded in training (the setup
    ``randomised-commands``): it solves the nominal success check, unguarded, within the budget derived in
    ``learning_setups.py``, and its policy file reads its commands."""
    from learning_setups import SETUPS

    from invpend.runs.runner import train

    setup = SETUPS["randomised-commands"]
    result = train(setup.config(), tmp_path / "run")
    assert result.stopped_by == "success" and result.first_success <= setup.budget
    policy = load_policy(result.out)
    assert policy.past_commands == K
    traj = simulate(policy, duration=10.0)
    assert np.all(np.abs(np.mod(traj.states[250:, 2] + np.pi, 2 * np.pi) - np.pi) < 0.2)
