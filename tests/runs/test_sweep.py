"""invpend sweep: the grid's expansion, bad grids, reuse after a kill, and the Ray backend."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from invpend.cli import main
from invpend.runs.sweep import grid_jobs

TINY = """
agent = ["ddpg", "improved-ddpg"]
preset = "fast"
seeds = [0]
max_episodes = 2
checkpoint_every = 1

[agent_config]
replay_capacity = 10000
random_steps = 200
"""


def test_lists_sweep_and_scalars_stay():
    jobs = grid_jobs({"agent": ["ddpg", "improved-ddpg"], "preset": "fast", "seeds": [0, 1], "max_episodes": 7,
                      "agent_config": {"small_pool": [True, False], "hidden": [64, 64]}})
    assert len(jobs) == 2 * 2 * 2
    assert {j.cell for j in jobs} == {"agent-ddpg_small_pool-true", "agent-ddpg_small_pool-false",
                                      "agent-improved-ddpg_small_pool-true", "agent-improved-ddpg_small_pool-false"}
    for j in jobs:
        settings = dict(j.settings)
        assert j.cfg.agent == settings["agent"]
        assert j.cfg.agent_config.small_pool == settings["agent_config.small_pool"]
        assert j.cfg.max_episodes == 7 and j.cfg.agent_config.hidden == (64, 64) and j.cfg.initial == "anywhere"
        assert j.cfg.seed == j.seed
    improved = next(j for j in jobs if j.cell == "agent-improved-ddpg_small_pool-true")
    assert improved.cfg.agent_config.twin_critics  # the agent's own switches, then the grid's
    hidden = grid_jobs({"agent_config": {"hidden": [[64, 64], [128, 200]]}})
    assert [j.cfg.agent_config.hidden for j in hidden] == [(64, 64), (128, 200)]


@pytest.mark.parametrize("text,needle", [
    ("", "empty"),
    ("agent = []\n", "empty list"),
    ("wheels = 3\n", "unknown key 'wheels'"),
    ("max_episodes = ['a']\n", "max_episodes must be int"),
    ("[agent_config]\ntau = [0.5, 2.0]\n", "tau"),
    ("seeds = [-1]\n", "seeds"),
    ("preset = 'slow'\n", "unknown preset"),
    ("agent = 'ddqn'\n", "unknown agent"),
    ("[plant]\npole_mass = -1.0\n", "pole_mass"),
    ("max_episodes = \n", "not valid TOML"),
])
def test_bad_grids_are_one_line_and_exit_2(tmp_path, capsys, text, needle):
    grid = tmp_path / "grid.toml"
    grid.write_text(text)
    code = main(["sweep", str(grid), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # nothing started


def test_unreachable_ray_address_and_bad_flags(tmp_path, capsys):
    grid = tmp_path / "grid.toml"
    grid.write_text(TINY)
    assert main(["sweep", str(grid), "--out", str(tmp_path / "o"), "--backend", "ray", "--address", "127.0.0.1:1"]) == 2
    assert "cannot reach a Ray cluster" in capsys.readouterr().err
    assert main(["sweep", str(grid), "--out", str(tmp_path / "o"), "--address", "127.0.0.1:1"]) == 2
    assert main(["sweep", str(grid), "--out", str(tmp_path / "o"), "--backend", "slurm"]) == 2


def _results(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if not k.startswith("wall_s")} for row in csv.DictReader(f)]


@pytest.mark.slow
def test_killed_sweep_completes_without_redoing_finished_runs(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text(TINY)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "invpend", "sweep", str(grid), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first = out / "agent-ddpg" / "seed-0"
    deadline = time.time() + 300
    while not (first / "metrics.json").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert (first / "metrics.json").exists() and not (out / "results.csv").exists()
    finished = {p: p.stat().st_mtime_ns for p in first.iterdir()}
    assert main(["sweep", str(grid), "--out", str(out), "--workers", "1"]) == 0
    assert {p: p.stat().st_mtime_ns for p in first.iterdir()} == finished  # reused, not trained again
    rows = _results(out / "results.csv")
    assert [r["cell"] for r in rows] == ["agent-ddpg", "agent-improved-ddpg"]
    assert all(r["status"] == "max_episodes" and r["episodes"] == "2" for r in rows)
    assert rows[0]["white-noise.rms_force"] != ""  # the trained policy was measured


@pytest.mark.twin
@pytest.mark.slow
@pytest.mark.cluster
def test_ray_backend_gives_the_same_results_as_local(tmp_path):
    pytest.importorskip("ray", reason="the 'cluster' extra is not installed")
    grid = tmp_path / "grid.toml"
    grid.write_text(TINY.replace("max_episodes = 2", "max_episodes = 1"))
    assert main(["sweep", str(grid), "--out", str(tmp_path / "local")]) == 0
    assert main(["sweep", str(grid), "--out", str(tmp_path / "ray"), "--backend", "ray", "--workers", "2"]) == 0
    local, ray = _results(tmp_path / "local" / "results.csv"), _results(tmp_path / "ray" / "results.csv")
    assert local == ray and len(local) == 2


def test_a_config_written_before_a_field_was_added_still_matches():
    from invpend.runs.config_file import same_config, to_toml
    from invpend.training.config import TrainConfig

    text = to_toml(TrainConfig())
    older = "\n".join(line for line in text.splitlines() if not line.startswith("critic_action_input"))
    assert older != text and same_config(older, text)
    assert not same_config(text, to_toml(TrainConfig(max_episodes=7)))
    assert not same_config("not = [valid", text)


def test_workers_end_with_their_parent(tmp_path):
    """A pool's worker gets SIGTERM when the process that started it dies, even by SIGKILL."""
    pid_file = tmp_path / "worker.pid"
    script = f"""
import multiprocessing as mp, os, time
from concurrent.futures import ProcessPoolExecutor
from invpend.host.xla import worker_initializer

def work(path):
    open(path, "w").write(str(os.getpid()))
    time.sleep(120)

if __name__ == "__main__":
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=worker_initializer) as pool:
        pool.submit(work, {str(pid_file)!r}).result()
"""
    (tmp_path / "parent.py").write_text(script)
    parent = subprocess.Popen([sys.executable, str(tmp_path / "parent.py")])
    deadline = time.time() + 60
    while not (pid_file.exists() and pid_file.read_text()) and time.time() < deadline:
        time.sleep(0.1)
    worker = int(pid_file.read_text())
    parent.kill()
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(worker, signal.SIGKILL)
    pytest.fail("the worker outlived its parent")


def test_the_policy_metrics_are_fields_of_the_metrics():
    from invpend.evaluation.metrics import METRICS
    from invpend.runs.sweep import POLICY_METRICS

    assert set(POLICY_METRICS) <= set(METRICS)
