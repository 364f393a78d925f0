"""Runs: determinism, several seeds, resume after SIGKILL, divergence, bad checkpoints and configs."""

import os
import signal
import subprocess
import sys
import time
import tomllib

import jax
import numpy as np
import pytest
from run_files import progress_without_wall

from invpend.cli import main
from invpend.rig.params import PlantParams
from invpend.runs.runner import load_run_config

pytestmark = pytest.mark.usefixtures("float64")

# A small, fast run: 200-step episodes, a small replay pool, the small pool on.
FAST = """
[task]
max_steps = 200
[agent_config]
replay_capacity = 20000
pool_capacity = 2000
"""


@pytest.fixture
def fast_config(tmp_path):
    p = tmp_path / "fast.toml"
    p.write_text(FAST)
    return p


def start_interruptible_run(tmp_path, fast_config, checkpoint_every: int, rows: int):
    """A reference run of 8 episodes, and a second one started in the background and left running
    once its progress.csv has ``rows`` episodes: (process, its folder, the reference folder)."""
    args = ["--config", str(fast_config), "--max-episodes", "8", "--stop", "none",
            "--checkpoint-every", str(checkpoint_every)]
    ref = train_cli(*args, "--out", str(tmp_path / "ref"))
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "invpend", "train", *args, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    progress = out / "progress.csv"
    deadline = time.time() + 300
    while time.time() < deadline and not (progress.exists() and len(progress.read_text().splitlines()) >= 1 + rows):
        time.sleep(0.05)
    return proc, out, tmp_path / "ref"


def train_cli(*argv):
    return subprocess.run([sys.executable, "-m", "invpend", "train", *argv], capture_output=True, text=True,
                          timeout=600)


@pytest.mark.twin
@pytest.mark.slow
def test_same_seed_same_progress_and_files(tmp_path, fast_config, capsys):
    for name in ("a", "b"):
        assert main(["train", "--config", str(fast_config), "--max-episodes", "4", "--stop", "none",
                     "--out", str(tmp_path / name)]) == 0
    capsys.readouterr()
    a, b = progress_without_wall(tmp_path / "a/progress.csv"), progress_without_wall(tmp_path / "b/progress.csv")
    assert a == b and len(a) == 4
    assert [int(r["episode"]) for r in a] == [1, 2, 3, 4]
    assert int(a[-1]["steps"]) > 0 and int(a[-1]["updates"]) > 0
    for name in ("config.toml", "checkpoint.npz", "policy.npz", "policy.json"):
        assert (tmp_path / "a" / name).exists()
    text = (tmp_path / "a/config.toml").read_text()
    assert 'agent = "improved-ddpg"' in text and "duration = 4.0" in text and "twin_critics = true" in text
    # what the numbers depend on besides the configuration, ignored when the file is read back as one
    provenance = tomllib.loads(text)["provenance"]
    assert provenance["jax"] == jax.__version__ and provenance["jaxlib"] and provenance["cpu"] and provenance["xla_isa"]
    assert int(provenance["cpus"]) >= 1  # XLA partitions some loops by the cores the process may use
    assert load_run_config(tmp_path / "a").max_episodes == 4


@pytest.mark.slow
def test_policy_round_trip_runs_in_simulate(tmp_path, fast_config, capsys):
    import jax.numpy as jnp

    from invpend.agents.ddpg import networks
    from invpend.controllers.policy import load_policy
    from invpend.runs.checkpoint import load
    from invpend.runs.runner import load_run_config
    from invpend.training.episode import init_carry

    out = tmp_path / "run"
    assert main(["train", "--config", str(fast_config), "--max-episodes", "2", "--out", str(out)]) == 0
    cfg = load_run_config(out)
    carry, _, _ = load(out / "checkpoint.npz", init_carry(cfg))
    policy = load_policy(out)
    obs = np.random.default_rng(0).normal(size=(20, 5)).astype(np.float32)
    actor = networks(cfg.agent_config, cfg.plant.force_limit).actor
    jax_actions = np.asarray(actor.apply(carry.agent.actor, jnp.asarray(obs)))[:, 0]
    np_actions = np.array([policy.action(o) for o in obs])
    np.testing.assert_allclose(np_actions, jax_actions, atol=1e-5)
    capsys.readouterr()
    assert main(["simulate", "--controller", f"policy:{out}", "--json", "--duration", "2"]) == 0
    assert '"controller": "policy:' in capsys.readouterr().out


@pytest.mark.twin
@pytest.mark.slow
def test_seeds_together_equal_seeds_alone(tmp_path, fast_config):
    proc = train_cli("--config", str(fast_config), "--max-episodes", "3", "--stop", "none", "--seeds", "0,1",
                     "--out", str(tmp_path / "both"))
    assert proc.returncode == 0, proc.stderr
    proc = train_cli("--config", str(fast_config), "--max-episodes", "3", "--stop", "none", "--seed", "1",
                     "--out", str(tmp_path / "alone"))
    assert proc.returncode == 0, proc.stderr
    together = progress_without_wall(tmp_path / "both/seed-1/progress.csv")
    assert together == progress_without_wall(tmp_path / "alone/progress.csv")
    assert together != progress_without_wall(tmp_path / "both/seed-0/progress.csv")


@pytest.mark.twin
@pytest.mark.slow
def test_resume_after_sigkill_gives_the_same_progress(tmp_path, fast_config):
    proc, out, ref = start_interruptible_run(tmp_path, fast_config, checkpoint_every=2, rows=5)
    progress = out / "progress.csv"
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    done = len(progress.read_text().splitlines()) - 1
    assert 5 <= done < 8, "killed mid-run"
    resumed = train_cli("--resume", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert progress_without_wall(progress) == progress_without_wall(ref / "progress.csv")


@pytest.mark.twin
@pytest.mark.slow
def test_resume_with_a_larger_budget_extends_the_run_exactly(tmp_path, fast_config, capsys):
    """A run of 3 episodes resumed with ``--max-episodes 5`` is the run of 5 from the start, row for row and weight for
    weight, and its config.toml records the new budget (a later ``--resume`` continues to it)."""
    common = ["--config", str(fast_config), "--stop", "none", "--seed", "4"]
    assert main(["train", *common, "--max-episodes", "5", "--out", str(tmp_path / "long")]) == 0
    assert main(["train", *common, "--max-episodes", "3", "--out", str(tmp_path / "short")]) == 0
    assert main(["train", "--resume", str(tmp_path / "short"), "--max-episodes", "5"]) == 0
    capsys.readouterr()
    long, short = tmp_path / "long", tmp_path / "short"
    assert progress_without_wall(short / "progress.csv") == progress_without_wall(long / "progress.csv")
    a, b = np.load(short / "policy.npz"), np.load(long / "policy.npz")
    assert all(np.array_equal(a[k], b[k]) for k in b.files)
    assert "max_episodes = 5\n" in (short / "config.toml").read_text()


@pytest.mark.slow
def test_corrupt_and_mismatched_checkpoints_are_exit_2(tmp_path, fast_config, capsys):
    out = tmp_path / "run"
    assert main(["train", "--config", str(fast_config), "--max-episodes", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    ck = out / "checkpoint.npz"
    good = ck.read_bytes()
    ck.write_bytes(good[: len(good) // 2])
    assert main(["train", "--resume", str(out)]) == 2
    assert "corrupt" in capsys.readouterr().err
    ck.write_bytes(good)
    cfg = out / "config.toml"
    cfg.write_text(cfg.read_text().replace("replay_capacity = 20000", "replay_capacity = 30000"))
    assert main(["train", "--resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert "does not match" in err or "another configuration" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_divergence_stops_with_a_message_and_keeps_the_checkpoint(tmp_path, capsys):
    cfg = tmp_path / "wild.toml"
    cfg.write_text(FAST + "critic_lr = 1e38\nactor_lr = 1e38\n")
    out = tmp_path / "run"
    code = main(["train", "--config", str(cfg), "--max-episodes", "30", "--stop", "none", "--checkpoint-every", "1",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 3 and "diverged" in err and len(err.strip().splitlines()) == 1
    good = len(progress_without_wall(out / "progress.csv"))
    assert good < 30 and f"({good} episodes)" in err
    if good:  # the last good checkpoint is there and holds only finite progress
        from invpend.runs.checkpoint import load
        from invpend.runs.runner import load_run_config
        from invpend.training.episode import init_carry

        _, meta, _ = load(out / "checkpoint.npz", init_carry(load_run_config(out)))
        assert len(meta["rows"]) == good and all(np.isfinite(r["q0"]) for r in meta["rows"])


@pytest.mark.parametrize("content,needle", [
    ("bogus = 1\n", "unknown key 'bogus'"),
    ("[agent_config]\nwarp = 2\n", "unknown key 'warp'"),
    ("[agent_config]\ndiscount = 2.0\n", "discount"),
    ("max_episodes = 'many'\n", "max_episodes"),
    ("this is not toml", "not valid TOML"),
    ("agent = 'sac'\n[agent_config]\nou_sigma = 0.3\n", "ou_sigma does not apply to agent sac"),
    ("agent = 'td3'\n[agent_config]\nupdates_per_step = 0\n", "updates_per_step must be a whole number from 1 to 100"),
    ("agent = 'sac'\n[agent_config]\nn_step = 0\n", "n_step must be a whole number from 1 to 1,000"),
    ("warmup_noise = -0.1\n", "warmup_noise must be a number >= 0"),
    ("warmup_noise = nan\n", "warmup_noise must be a number >= 0"),
    ("track_guard = 1\n", "track_guard must be bool"),
    ("[agent_config]\nmodel_ensemble = -2\n", "model_ensemble must be a whole number from 0 to 100"),
    ("[agent_config]\nmodel_hidden = []\n", "model_hidden must be 1 to 8 whole numbers"),
    ("[agent_config]\nmodel_fraction = 2.0\n", "model_fraction must be in [0, 1]"),
])
def test_bad_configs_are_exit_2(tmp_path, capsys, content, needle):
    p = tmp_path / "c.toml"
    p.write_text(content)
    assert main(["train", "--config", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("argv,needle", [
    (["--agent", "ppo"], "invalid choice"),
    (["--seeds", "0,x"], "comma-separated"),
    (["--seeds", "1,1"], "distinct"),
    (["--max-episodes", "0"], ">= 1"),
    (["--resume", "/nonexistent-run"], "no such run folder"),
    (["--config", "/nonexistent.toml"], "does not exist"),
    (["--eval-every", "-1"], ">= 0"),
    (["--patience", "3"], "patience needs"),
    (["--preset", "fast", "--patience", "2", "--stop", "none"], "patience needs"),
    (["--randomize", "wheel=1:2"], "unknown variable 'wheel'"),
    (["--randomize", "pole_mass=2x:1x"], "LO must be below HI"),
    (["--randomize", "pole_mass=1x"], "expected NAME=LO:HI"),
    (["--randomize", "action_delay=0:5"], "within 0 to 3"),
    (["--randomize", "obs_noise=0:0.1", "--randomize", "obs_noise=0:0.2"], "twice"),
    (["--randomize", "cart_mass=-1:1"], "cart_mass"),
    (["--validate-on", "randomised"], "needs randomize"),
    (["--validate-on", "anywhere", "--randomize", "obs_noise=0:0.1"], "validate_on must be one of"),
    (["--randomize-from", "success"], "randomize_from needs randomize"),
    (["--randomize-from", "later", "--randomize", "obs_noise=0:0.1"], "randomize_from must be one of"),
    (["--past-commands", "-1"], ">= 0"),
    (["--warmup", "mpc"], "unknown warmup 'mpc'; choose from uniform, energy-lqr"),
    (["--warmup", "energy-lqr"], "set random_steps >= 1"),
    (["--agent", "sac", "--target-smoothing"], "target_smoothing does not apply to agent sac"),
])
def test_bad_train_flags(capsys, tmp_path, argv, needle):
    assert main(["train", *argv, "--out", str(tmp_path / "o")] if "--resume" not in argv else ["train", *argv]) == 2
    assert needle in capsys.readouterr().err


def test_non_empty_out_is_refused(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "f").write_text("")
    assert main(["train", "--out", str(tmp_path / "x")]) == 2
    assert "--resume" in capsys.readouterr().err


@pytest.mark.slow
def test_ablation_switches_reach_the_config(tmp_path, fast_config, capsys):
    out = tmp_path / "abl"
    assert main(["train", "--config", str(fast_config), "--max-episodes", "1", "--no-small-pool",
                 "--no-twin-critics", "--track-guard", "--out", str(out)]) == 0
    text = (out / "config.toml").read_text()
    assert "small_pool = false" in text and "twin_critics = false" in text and "target_smoothing = true" in text
    assert "track_guard = true" in text


@pytest.mark.slow
def test_presets(tmp_path, capsys):
    from invpend.agents.config import hanging_value
    from invpend.training.presets import apply_preset

    base = _improved_config()
    assert apply_preset(base, "paper") == base
    fast = apply_preset(base, "fast")
    assert fast.initial == "anywhere" and fast.agent_config.random_steps == 1250 and fast.eval_every == 5
    assert fast.agent_config.terminal_value == pytest.approx(hanging_value(0.995), abs=1e-3)
    assert fast.agent_config.twin_critics == base.agent_config.twin_critics
    assert main(["train", "--preset", "fast", "--max-episodes", "1", "--out", str(tmp_path / "f"),
                 "--config", str(_write(tmp_path, FAST))]) == 0
    text = (tmp_path / "f/config.toml").read_text()
    assert 'initial = "anywhere"' in text and 'noise = "gaussian"' in text
    assert main(["train", "--preset", "slow", "--out", str(tmp_path / "g")]) == 2


def _improved_config():
    from invpend.agents.config import AgentConfig
    from invpend.training.config import TrainConfig

    return TrainConfig(agent_config=AgentConfig.for_agent("improved-ddpg"))


def _write(tmp_path, text):
    p = tmp_path / "cfg.toml"
    p.write_text(text)
    return p


def test_terminal_value_enters_the_target():
    import jax
    import jax.numpy as jnp

    from invpend.agents import ddpg
    from invpend.agents.config import AgentConfig
    from invpend.agents.replay import Transitions

    cfg = AgentConfig.for_agent("ddpg", terminal_value=-987.0)
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    batch = Transitions(jnp.zeros((2, 5)), jnp.zeros((2, 1)), jnp.array([-100.0, -100.0]), jnp.zeros((2, 5)),
                        jnp.array([1.0, 1.0]))
    y = ddpg.critic_target(cfg, ddpg.networks(cfg, PlantParams().force_limit), state, batch, jax.random.PRNGKey(1))
    np.testing.assert_allclose(y, -100.0 - 0.995 * 987.0, rtol=1e-6)


@pytest.mark.twin
@pytest.mark.slow
def test_ctrl_c_saves_and_resume_continues_exactly(tmp_path, fast_config):
    proc, out, ref = start_interruptible_run(tmp_path, fast_config, checkpoint_every=100, rows=3)
    progress = out / "progress.csv"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    done = len(progress.read_text().splitlines()) - 1
    assert 3 <= done < 8
    from invpend.runs.checkpoint import load
    from invpend.runs.runner import load_run_config
    from invpend.training.episode import init_carry

    _, meta, _ = load(out / "checkpoint.npz", init_carry(load_run_config(out)))
    assert len(meta["rows"]) == done, "the checkpoint holds exactly the episodes in progress.csv"
    resumed = train_cli("--resume", str(out))
    assert resumed.returncode == 0, resumed.stderr
    assert progress_without_wall(progress) == progress_without_wall(ref / "progress.csv")


def test_seed_folders_are_ordered_by_number(tmp_path):
    from invpend.host.files import seed_folders
    from invpend.runs.config_file import to_toml
    from invpend.runs.runner import find_runs
    from invpend.training.config import TrainConfig

    for seed in (10, 2, 1):
        (tmp_path / f"seed-{seed}").mkdir()
        (tmp_path / f"seed-{seed}" / "config.toml").write_text(to_toml(TrainConfig(seed=seed)))
    (tmp_path / "seed-notes").mkdir()  # not a seed folder
    assert [p.name for p in seed_folders(tmp_path)] == ["seed-1", "seed-2", "seed-10"]
    cfg, seeds = find_runs(tmp_path)
    assert seeds == [1, 2, 10] and cfg.seed == 1


def test_a_run_status_reads_back_from_its_results_value():
    from invpend.runs.stopping import RunStatus

    assert RunStatus.of("success") is RunStatus.SUCCESS and RunStatus.of("max_episodes").finished
    assert RunStatus.of("failed: checkpoint in x was written with another configuration") is RunStatus.FAILED
    assert not RunStatus.of("diverged").finished and not RunStatus.INTERRUPTED.finished
    assert f"{RunStatus.FAILED}: reason" == "failed: reason" and str(RunStatus.PAPER) == "paper"
