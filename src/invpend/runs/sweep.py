"""Many training runs: a grid of configurations times seeds, on this machine's cores or on a Ray cluster.

A grid is a TOML file laid out like a run's ``config.toml`` (top-level keys such as ``agent``,
``max_episodes``, ``stop``; tables ``agent_config``, ``task``, ``plant``) plus ``preset`` and ``seeds``.
A list value is swept and a scalar fixed; a key whose value is itself a list (``hidden``) is swept by a
list of lists. Each cell of the grid times each seed is one run in ``DIR/<cell>/seed-N/``, laid out as
``invpend train`` lays it out, and one row of ``DIR/results.csv``.

Running the same sweep again reuses finished runs (their ``metrics.json``) and resumes unfinished ones
from their checkpoints. A run that fails or diverges is recorded with its status and the others go on.

Backends: ``local`` (default) is a pool of spawned processes, one XLA thread each; ``ray`` submits each
run as a Ray task (``pip install 'invpend[cluster]'``), to the cluster at ``address`` or to a Ray started
on this machine. A run's numbers are the same on either backend: each process runs the same compiled
program.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import os
import re
import shutil
import socket
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from invpend.agents.config import AgentConfig
from invpend.controllers.policy import load_policy
from invpend.envs.task import initial_state
from invpend.errors import ConfigError, InvpendError, UsageError
from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import EXPERIMENT_DURATION, EXPERIMENTS, simulate
from invpend.host.files import atomic_write
from invpend.host.xla import worker_flags
from invpend.rig.disturbances import scenario
from invpend.runs.config_file import SECTIONS, from_dict, read_toml, same_config, to_toml
from invpend.runs.pool import in_processes
from invpend.runs.progress import read_progress
from invpend.runs.runner import RunResult, train
from invpend.runs.stopping import Diverged, RunStatus
from invpend.training.config import TrainConfig
from invpend.training.presets import PRESETS, apply_preset

BACKENDS = ("local", "ray")
GRID_ONLY = ("preset", "seeds")
"""Keys of a grid that are not part of a run's configuration."""
POLICY_METRICS = ("balanced", "swing_up_time", "settled_max_abs_x_dot", "settled_max_abs_theta",
                  "settled_max_abs_theta_dot", "max_abs_x", "recovery_time", "recovery_settled", "rms_force")
"""The trained policy's metrics recorded per experiment (:func:`invpend.evaluation.metrics.metrics`)."""
RUN_COLUMNS = ("status", "solved", "episodes_to_success", "steps_to_success", "episodes_to_controller",
               "episodes_to_paper_window", "episodes_to_paper_cumulative", "episodes", "wall_s", "wall_s_to_success",
               "q0_bias")
METRICS_FILE = "metrics.json"


@dataclass(frozen=True)
class Job:
    """One training run of a sweep."""

    cell: str
    """The cell's folder name."""
    settings: tuple[tuple[str, Any], ...]
    """The swept values that make the cell, as (dotted key, value)."""
    seed: int
    cfg: TrainConfig

    def folder(self, out: Path) -> Path:
        return Path(out) / self.cell / f"seed-{self.seed}"


@dataclass
class SweepResult:
    """The rows of ``results.csv``, and each run's progress rows for the figures."""

    rows: list[dict]
    runs: dict = field(default_factory=dict)  # (cell, seed) -> RunResult

    def cell(self, name: str) -> dict:
        """The :class:`~invpend.runs.runner.RunResult` of each seed of one cell."""
        return {seed: r for (c, seed), r in self.runs.items() if c == name}


# --- the grid ---------------------------------------------------------------------------------------

def _is_list_valued(section: str | None, key: str) -> bool:
    """Whether a key's own value is a list (``hidden``): then a list of lists sweeps it."""
    cls = SECTIONS.get(section, TrainConfig) if section else TrainConfig
    fields = {f.name: f for f in dataclasses.fields(cls)}
    return key in fields and isinstance(fields[key].default, (tuple, list))


def _axes(grid: dict) -> list[tuple[str | None, str, list]]:
    """Every (section, key, values) of the grid; a fixed value is a list of one."""
    axes = []
    for key, value in grid.items():
        if key == "seeds":
            continue
        if key in SECTIONS:
            if not isinstance(value, dict):
                raise ConfigError(f"{key} must be a table")
            axes += [(key, k, _values(key, k, v)) for k, v in value.items()]
        else:
            axes.append((None, key, _values(None, key, value)))
    return axes


def _values(section: str | None, key: str, value) -> list:
    where = f"{section}.{key}" if section else key
    if isinstance(value, dict):
        raise ConfigError(f"{where} must be a value or a list of values, not a table")
    swept = isinstance(value, list) and (not _is_list_valued(section, key) or (value and isinstance(value[0], list)))
    values = value if swept else [value]
    if not values:
        raise ConfigError(f"{where} is an empty list: nothing to sweep")
    return values


def _seeds(grid: dict) -> list[int]:
    seeds = grid.get("seeds", [0])
    seeds = seeds if isinstance(seeds, list) else [seeds]
    if not seeds or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds):
        raise ConfigError(f"seeds must be a list of whole numbers >= 0, got {grid.get('seeds')!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError("seeds must be distinct")
    return seeds


def _cell_name(settings) -> str:
    if not settings:
        return "default"
    text = "_".join(f"{key.split('.')[-1]}-{json.dumps(v) if isinstance(v, list) else v}" for key, v in settings)
    return re.sub(r"[^A-Za-z0-9._=-]+", "-", text).strip("-").lower()


def cell_config(values: dict[tuple[str | None, str], Any]) -> TrainConfig:
    """The configuration of one cell: the agent's defaults, its preset, then the cell's values."""
    agent = values.get((None, "agent"), TrainConfig().agent)
    preset = values.get((None, "preset"), "paper")
    if not isinstance(agent, str) or not isinstance(preset, str):
        raise ConfigError("agent and preset must be strings")
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    try:
        base = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent(agent)), preset)
    except InvpendError as e:
        raise ConfigError(str(e)) from None
    data: dict[str, Any] = {}
    for (section, key), value in values.items():
        if section is None and key in GRID_ONLY + ("agent",):
            continue
        (data.setdefault(section, {}) if section else data)[key] = value
    return from_dict(data, base)


def grid_jobs(grid: dict) -> list[Job]:
    """Every run of ``grid`` (as TOML gives it), validated before any runs: unknown keys, wrong types,
    empty lists and bad values raise :class:`~invpend.errors.ConfigError`."""
    if not isinstance(grid, dict) or not grid:
        raise ConfigError("the grid is empty")
    seeds = _seeds(grid)
    axes = _axes(grid)
    swept = [(s, k) for s, k, v in axes if len(v) > 1]
    jobs = []
    for combo in itertools.product(*(v for _, _, v in axes)):
        values = {(s, k): v for (s, k, _), v in zip(axes, combo, strict=True)}
        cfg = cell_config(values)
        settings = tuple((f"{s}.{k}" if s else k, values[(s, k)]) for s, k in swept)
        jobs += [Job(_cell_name(settings), settings, seed, cfg.replace(seed=seed)) for seed in seeds]
    names = [j.cell for j in jobs]
    if len(set(names)) * len(seeds) != len(names):
        raise ConfigError("two cells of the grid have the same folder name; give the swept values distinct spellings")
    return jobs


def load_grid(path: str | Path) -> list[Job]:
    """The runs of the grid file at ``path``."""
    return grid_jobs(read_toml(path, "grid"))


# --- one run ----------------------------------------------------------------------------------------

def _policy_metrics(run_dir: Path) -> dict:
    try:
        policy = load_policy(run_dir)
    except InvpendError:
        return {}
    out = {}
    for exp in EXPERIMENTS:
        m = metrics(simulate(policy, disturbance=scenario(exp), initial_state=initial_state("hanging"),
                             duration=EXPERIMENT_DURATION))
        out.update({f"{exp}.{k}": m[k] for k in POLICY_METRICS})
    return out


def _summary(result: RunResult, status: str) -> dict:
    rows = result.rows
    first = result.first_success
    biases = [r["q0_hanging"] - r["true_q0"] for r in rows if r.get("true_q0") is not None]
    return {
        "status": status,
        "solved": first is not None,
        "episodes_to_success": first,
        "steps_to_success": rows[first - 1]["steps"] if first else None,
        "episodes_to_controller": result.first_controller,
        "episodes_to_paper_window": result.first_paper,
        "episodes_to_paper_cumulative": result.first_paper_cumulative,
        "episodes": len(rows),
        "wall_s": rows[-1]["wall_s"] if rows else 0.0,
        "wall_s_to_success": rows[first - 1]["wall_s"] if first else None,
        "q0_bias": sum(biases) / len(biases) if biases else None,
    }


def run_job(cfg_text: str, folder: str, replace_mismatched: bool = False) -> dict:
    """Train one run into ``folder`` (resuming or reusing what is there) and measure its policy.

    :param replace_mismatched: a folder holding a run of another configuration is emptied and trained anew
        (otherwise that run is reported as failed, and nothing is deleted)
    :return: the run's columns of ``results.csv`` (:data:`RUN_COLUMNS` and the policy's metrics)
    """
    out = Path(folder)
    cached = out / METRICS_FILE
    existing = (out / "config.toml").read_text() if (out / "config.toml").is_file() else None
    if existing is not None and cached.is_file() and same_config(existing, cfg_text):
        return json.loads(cached.read_text())
    cfg = from_dict(tomllib.loads(cfg_text))
    if replace_mismatched and existing is not None and not same_config(existing, cfg_text):
        shutil.rmtree(out)
    try:
        result = train(cfg, out, resume=(out / "config.toml").is_file())  # a run begun here goes on
        status = result.stopped_by
    except Diverged:
        status = RunStatus.DIVERGED
        result = RunResult(out, read_progress(out / "progress.csv"), status)
    except InvpendError as e:
        return {"status": f"{RunStatus.FAILED}: {e}"}
    record = {**_summary(result, status), **_policy_metrics(out)}
    if status != RunStatus.INTERRUPTED:
        atomic_write(cached, lambda f: f.write(json.dumps(record, indent=1).encode()))
    return record


def _run_job_tuple(args):
    return run_job(*args)


# --- backends ---------------------------------------------------------------------------------------

def check_address(address: str | None) -> None:
    """Fail at once with one line if a Ray address cannot be reached (before any run starts)."""
    if address is None or address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=5):
            pass
    except (OSError, ValueError):
        raise UsageError(f"cannot reach a Ray cluster at {address}") from None


def _ray(tasks, workers: int, address: str | None, on_done):
    try:
        import ray  # the optional 'cluster' extra
    except ImportError:
        raise UsageError("the ray backend needs Ray: pip install 'invpend[cluster]'") from None
    check_address(address)
    env = {"env_vars": {"XLA_FLAGS": worker_flags()}}  # the user's flags and one thread, as local workers get
    started = not ray.is_initialized()
    if started:
        kwargs = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        ray.init(runtime_env=env, log_to_driver=False, **kwargs)
    try:
        remote = ray.remote(num_cpus=1)(_run_job_tuple)
        pending = {remote.remote(t): i for i, t in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                on_done(pending.pop(ref), ray.get(ref))
    finally:
        if started:
            ray.shutdown()


def run_sweep(jobs: list[Job], out: Path, backend: str = "local", workers: int | None = None,
              address: str | None = None, replace_mismatched: bool = False, on_done=None) -> SweepResult:
    """Run ``jobs`` into ``out`` and write ``out/results.csv``.

    :param workers: runs at a time (default: one per core); on Ray, the local cluster's size
    :param address: the Ray cluster's address (``--address``); None starts a Ray on this machine
    :param on_done: called with (job, its results row) as each run ends
    """
    if backend not in BACKENDS:
        raise UsageError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if address and backend != "ray":
        raise UsageError("--address goes with --backend ray")
    if not jobs:
        raise ConfigError("the grid has no runs")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    tasks = [(to_toml(j.cfg), str(j.folder(out)), replace_mismatched) for j in jobs]
    records: dict[int, dict] = {}

    def done(i, record):
        records[i] = record
        if on_done:
            on_done(jobs[i], record)

    if backend == "ray":
        _ray(tasks, workers, address, done)
    elif workers == 1:
        for i, t in enumerate(tasks):
            done(i, run_job(*t))
    else:
        for i, record in in_processes(_run_job_tuple, tasks, workers):
            done(i, record)
    rows = [{"cell": j.cell, **dict(j.settings), "seed": j.seed, **records[i]} for i, j in enumerate(jobs)]
    write_results(out / "results.csv", jobs, rows)
    runs = {}
    for j, row in zip(jobs, rows, strict=True):
        progress = j.folder(out) / "progress.csv"
        if progress.is_file():
            status = RunStatus.of(str(row.get("status", RunStatus.FAILED)))
            runs[(j.cell, j.seed)] = RunResult(j.folder(out), read_progress(progress), status)
    return SweepResult(rows, runs)


def results_columns(jobs: list[Job]) -> list[str]:
    swept = list(dict.fromkeys(key for j in jobs for key, _ in j.settings))
    policy = [f"{exp}.{m}" for exp in EXPERIMENTS for m in POLICY_METRICS]
    return ["cell", *swept, "seed", *RUN_COLUMNS, *policy]


def _cell_text(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float):
        return repr(v)
    return json.dumps(v) if isinstance(v, list) else str(v)


def write_results(path: Path, jobs: list[Job], rows: list[dict]) -> None:
    """``results.csv``: one row per run (empty cells where a value does not exist)."""
    columns = results_columns(jobs)

    def write(f):
        text = [",".join(columns)]
        for row in rows:
            cells = [_cell_text(row.get(c)) for c in columns]
            text.append(",".join(f'"{c}"' if "," in c else c for c in cells))
        f.write(("\n".join(text) + "\n").encode())

    atomic_write(path, write)


def read_results(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
