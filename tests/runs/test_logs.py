"""What a run logs beside its policy: the updates' losses as per-episode means out of the compiled episode, the
TensorBoard event files of ``train --tensorboard``, and the commands' JSON."""

import glob
import json
import math
import struct

import jax
import numpy as np
import pytest

import invpend
from invpend.cli import main
from invpend.envs.task import TaskConfig
from invpend.runs.logs import BY_STEPS, FOLDER, SCALARS
from invpend.training.episode import init_carry, make_episode_fn

TINY = dict(max_episodes=3, seed=0, task=TaskConfig(duration=1.2), true_q0_every=100)


def _events(run) -> dict:
    """{tag: {step: value}} of a run's TensorBoard event files (the TFRecord framing, read here without TensorFlow)."""
    from tensorboardX.proto import event_pb2

    found = {}
    for path in glob.glob(str(run / FOLDER / "*")):
        data, i = open(path, "rb").read(), 0
        while i < len(data):
            n = struct.unpack("Q", data[i:i + 8])[0]
            event = event_pb2.Event()
            event.ParseFromString(data[i + 12:i + 12 + n])
            i += 12 + n + 4
            for value in event.summary.value:
                found.setdefault(value.tag, {})[event.step] = value.simple_value
    return found


@pytest.mark.slow
@pytest.mark.twin
def test_logging_the_losses_changes_no_number():
    cfg = invpend.make_config(agent="sac", preset="efficient", **TINY)
    with jax.enable_x64(True):
        carry = init_carry(cfg)
        plain, _ = jax.jit(make_episode_fn(cfg, log_losses=False))(carry)
        logged, stats = jax.jit(make_episode_fn(cfg))(carry)
    for a, b in zip(jax.tree_util.tree_leaves(plain), jax.tree_util.tree_leaves(logged), strict=True):
        np.testing.assert_array_equal(a, b)
    assert set(stats.losses) == {"critic_loss", "actor_loss", "q_mean", "alpha"}


@pytest.mark.slow
def test_the_temperature_logged_is_the_one_sac_used_in_the_episode():
    """SAC's logged alpha is the mean of the temperatures its updates used: between the episode's first and last."""
    cfg = invpend.make_config(agent="sac", preset="efficient", **TINY)
    with jax.enable_x64(True):
        episode = jax.jit(make_episode_fn(cfg))
        carry = init_carry(cfg)
        alphas = [float(np.exp(carry.agent.log_alpha))]
        checked = 0
        for _ in range(5):
            carry, stats = episode(carry)
            alphas.append(float(np.exp(carry.agent.log_alpha)))
            logged = float(stats.losses["alpha"])
            if alphas[-1] != alphas[-2]:  # the episode learned (the first 128 steps only fill the pool)
                low, high = sorted(alphas[-2:])
                assert low * 0.999 <= logged <= high * 1.001
                checked += 1
            else:
                assert math.isnan(logged)
        # the temperature falls while the policy's entropy is above its target
        assert checked >= 3 and alphas[-1] < alphas[0]


@pytest.mark.slow
def test_an_episode_that_learned_nothing_logs_no_loss(tmp_path):
    cfg = invpend.make_config(preset="efficient", **TINY)
    cfg = cfg.replace(agent_config=cfg.agent_config.replace(learning_starts=100))
    run = invpend.train(cfg, tmp_path / "run")
    first, last = run.rows[0], run.rows[-1]
    assert first["critic_loss"] is None and first.get("alpha") is None  # 60 steps stored, none learned
    assert last["critic_loss"] is not None and last["critic_loss"] >= 0 and math.isfinite(last["actor_loss"])


@pytest.mark.slow
def test_tensorboard_holds_each_rows_values(tmp_path):
    run = invpend.train(invpend.make_config(agent="sac", preset="efficient", **TINY), tmp_path / "run",
                        tensorboard=True)
    events = _events(run.out)
    for column, tag in SCALARS.items():
        for row in run.rows:
            if row.get(column) is not None:
                assert events[tag][row["episode"]] == pytest.approx(float(row[column]), rel=1e-6)
                assert events[BY_STEPS + tag][row["steps"]] == pytest.approx(float(row[column]), rel=1e-6)
    assert sorted(events[BY_STEPS + "episode/reward"]) == [row["steps"] for row in run.rows]  # SB3's axis
    assert set(events["time/episode_s"]) == {1, 2, 3} and all(v > 0 for v in events["time/steps_per_s"].values())


@pytest.mark.slow
def test_train_json_and_its_tensorboard_flag(tmp_path, capsys):
    code = main(["train", "--preset", "efficient", "--max-episodes", "1", "--out", str(tmp_path / "run"), "--json",
                 "--tensorboard"])
    out = capsys.readouterr().out
    record = json.loads(out)
    assert code == 0 and record["runs"][0]["episodes"] == 1 and record["runs"][0]["folder"] == str(tmp_path / "run")
    assert glob.glob(str(tmp_path / "run" / FOLDER / "events.out.tfevents.*"))


def test_without_the_writer_tensorboard_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_tensorboardx(name, *args, **kwargs):
        if name.startswith("tensorboardX"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tensorboardx)
    code = main(["train", "--preset", "efficient", "--out", str(tmp_path / "run"), "--tensorboard"])
    err = capsys.readouterr().err
    assert code == 2 and "invpend[logs]" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_robustness_and_export_print_json(tmp_path, capsys, trained_run):
    code = main(["robustness", "--controller", "lqr", "--grid", "pole_mass=0.5x:2x:2", "--out", str(tmp_path / "map"),
                 "--duration", "2", "--json"])
    record = json.loads(capsys.readouterr().out)
    assert code == 0 and record["maps"][0]["controller"] == "lqr" and 0 <= record["maps"][0]["held_fraction"] <= 1
    result, _ = trained_run
    code = main(["export", str(result.out), "--format", "c", "--out", str(tmp_path / "policy.c"), "--json"])
    record = json.loads(capsys.readouterr().out)
    assert code == 0 and str(tmp_path / "policy.c") in record["written"]
