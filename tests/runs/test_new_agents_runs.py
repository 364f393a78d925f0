"""TD3 and SAC as runs: a run stopped by Ctrl-C resumes exactly where it stopped, the same seed gives the same
numbers, and the policy a run writes is its deterministic policy, in the policy file and in ONNX."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from run_files import interrupt_after, progress_without_wall

from invpend.envs.task import TaskConfig
from invpend.runs.config_file import resolve
from invpend.runs.runner import train

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("float64")]


def config(agent):
    cfg = resolve(agent, "fast", max_episodes=4, stop="none", checkpoint_every=1, seed=3)
    return cfg.replace(eval_every=2, true_q0_every=2, task=TaskConfig(duration=4),
                       agent_config=cfg.agent_config.replace(random_steps=300))


@pytest.mark.parametrize("agent", ["td3", "sac"])
def test_a_stopped_run_resumes_exactly_and_repeats_under_its_seed(agent, tmp_path):
    cfg = config(agent)
    train(cfg, tmp_path / "whole")

    first = train(cfg, tmp_path / "stopped", callback=interrupt_after(2))
    assert len(first.rows) == 2 and first.stopped_by == "interrupted"
    train(cfg, tmp_path / "stopped", resume=True)
    whole = progress_without_wall(tmp_path / "whole/progress.csv")
    assert len(whole) == 4 and whole == progress_without_wall(tmp_path / "stopped/progress.csv")
    for name in ("policy.npz", "last-policy.npz"):
        a, b = np.load(tmp_path / "whole" / name), np.load(tmp_path / "stopped" / name)
        assert all(np.array_equal(a[k], b[k]) for k in a.files)


@pytest.mark.parametrize("agent", ["td3", "sac"])
def test_the_policy_file_and_onnx_are_the_deterministic_policy(agent, tmp_path):
    ort = pytest.importorskip("onnxruntime", reason="the 'export' extra is not installed")
    from invpend import agents
    from invpend.agents.interface import policy_network
    from invpend.controllers.policy import load_policy
    from invpend.envs.task import observation
    from invpend.export import export
    from invpend.runs.checkpoint import load
    from invpend.training.episode import init_carry

    cfg = config(agent).replace(max_episodes=2, eval_every=0)
    train(cfg, tmp_path / "run")
    carry, _, _ = load(tmp_path / "run/checkpoint.npz", init_carry(cfg))
    states = np.random.default_rng(0).uniform(-2, 2, size=(200, 4)).astype(np.float32)
    obs = observation(jnp.asarray(states, float))
    if agent == "sac":  # the squashed mean of the Gaussian actor
        expected = np.tanh(np.asarray(agents.get("sac").networks(cfg.agent_config, 1.0).actor.apply(
            carry.agent.actor, obs)[0]))[:, 0]
    else:
        expected = np.asarray(policy_network(cfg.agent_config).apply(carry.agent.actor, obs))[:, 0]
    policy = load_policy(tmp_path / "run")
    np.testing.assert_allclose([policy.action(o) for o in np.asarray(obs, np.float32)], expected, atol=1e-5)
    export(tmp_path / "run", "onnx", tmp_path / "p.onnx")
    got = ort.InferenceSession(str(tmp_path / "p.onnx")).run(None, {"state": states})[0][:, 0]
    np.testing.assert_allclose(got, expected * cfg.plant.force_limit, atol=1e-4)
    assert jax.device_get(carry.steps) > 0
