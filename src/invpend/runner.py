"""Training runs: the loop between compiled episodes, its files, and several seeds at once.

A run's folder holds ``config.toml`` (the whole resolved configuration), ``progress.csv`` (one row
per episode: :data:`~invpend.training.PROGRESS_COLUMNS`), ``checkpoint.npz`` and the trained actor
(``policy.npz`` with ``policy.json``, which ``invpend simulate --controller policy:DIR`` runs).
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from invpend import checkpoint
from invpend.config import load_toml, to_toml
from invpend.training import PROGRESS_COLUMNS, TrainConfig

SINGLE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


class Diverged(RuntimeError):
    """A loss or Q value became NaN or infinite; the last good checkpoint is kept."""


@dataclass
class RunResult:
    out: Path
    rows: list[dict]
    stopped_by: str  # 'success', 'paper', 'max_episodes', 'interrupted'

    @property
    def first_success(self) -> int | None:
        return next((r["episode"] for r in self.rows if r["success"]), None)

    @property
    def first_paper(self) -> int | None:
        return next((r["episode"] for r in self.rows if r["paper_criterion"]), None)


def _format(value):
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_progress(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(PROGRESS_COLUMNS)
    for r in rows:
        w.writerow([_format(r[c]) for c in PROGRESS_COLUMNS])
    checkpoint.atomic_write(path, lambda f: f.write(buf.getvalue().encode()))


def read_progress(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        rows = []
        for r in csv.DictReader(f):
            rows.append({
                "episode": int(r["episode"]), "steps": int(r["steps"]), "updates": int(r["updates"]),
                "reward": float(r["reward"]), "avg_reward": float(r["avg_reward"]), "q0": float(r["q0"]),
                "paper_criterion": r["paper_criterion"] == "1", "success": r["success"] == "1",
                "wall_s": float(r["wall_s"]),
            })
        return rows


def export_policy(out: Path, cfg: TrainConfig, actor_params) -> None:
    """The actor as plain arrays (``policy.npz``) and a description (``policy.json``): enough to run it
    anywhere with a few lines of numpy (:mod:`invpend.controllers.policy`)."""
    from invpend._jax import jax

    params = jax.device_get(actor_params)["params"]
    layers = sorted(params, key=lambda name: int(name.split("_")[-1]))
    arrays = {}
    for i, name in enumerate(layers):
        arrays[f"w{i}"] = np.asarray(params[name]["kernel"], dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(params[name]["bias"], dtype=np.float32)
    meta = {
        "format": "invpend-policy-1",
        "agent": cfg.agent,
        "observation": ["sin(theta)", "cos(theta)", "theta_dot", "x", "x_dot"],
        "activations": ["relu"] * (len(layers) - 1) + ["tanh"],
        "force_limit": cfg.plant.force_limit,
        "layers": len(layers),
        "note": "force = force_limit * tanh(W_last ... relu(W0 obs + b0) ...), kernels are (inputs, outputs)",
    }
    checkpoint.atomic_write(out / "policy.npz", lambda f: np.savez(f, **arrays))
    checkpoint.atomic_write(out / "policy.json", lambda f: f.write(json.dumps(meta, indent=2).encode()))


class _interrupt_flag:
    """Within the block, Ctrl-C (SIGINT) or SIGTERM only raises a flag; the loop saves at the end of the
    episode under way and stops. An exception at an arbitrary line could leave the carry one episode
    ahead of the progress rows it would be saved with."""

    def __enter__(self):
        import signal
        import threading

        self._flag = False
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._raise_flag)
        return lambda: self._flag

    def _raise_flag(self, signum, frame):
        self._flag = True

    def __exit__(self, *exc):
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def _paper_criterion(rows, cfg):
    window = [r["reward"] for r in rows[-cfg.paper_window:]]
    avg = float(np.mean(window))
    return avg, avg >= cfg.paper_threshold


def train(cfg: TrainConfig, out: Path, resume: bool = False, on_episode=None) -> RunResult:
    """Train one seed into ``out``; with ``resume``, continue from ``out/checkpoint.npz``.

    :param on_episode: called with each new progress row (for a progress bar)
    """
    from invpend._jax import jax
    from invpend.training import init_carry, make_episode_fn

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config_text = to_toml(cfg)
    template = init_carry(cfg)
    if resume and (out / "checkpoint.npz").exists():
        carry, meta = checkpoint.load(out / "checkpoint.npz", template)
        if meta.get("config") != config_text:
            raise checkpoint.CheckpointError(f"checkpoint in {out} was written with another configuration")
        rows = meta["rows"]
    else:
        carry, rows = template, []
        checkpoint.atomic_write(out / "config.toml", lambda f: f.write(config_text.encode()))
    write_progress(out / "progress.csv", rows)
    episode_fn = jax.jit(make_episode_fn(cfg))
    wall0 = time.perf_counter() - (rows[-1]["wall_s"] if rows else 0.0)

    def save(carry, rows):
        checkpoint.save(out / "checkpoint.npz", carry, {"config": config_text, "rows": rows})
        export_policy(out, cfg, carry.agent.actor)

    def stop_rule(row):
        if cfg.stop == "success" and row["success"]:
            return "success"
        if cfg.stop == "paper" and row["paper_criterion"]:
            return "paper"
        return None

    stopped = stop_rule(rows[-1]) if rows else None
    if stopped or len(rows) >= cfg.max_episodes:
        return RunResult(out, rows, stopped or "max_episodes")
    saved_at = len(rows)
    with _interrupt_flag() as interrupted:
        while len(rows) < cfg.max_episodes:
            new_carry, stats = episode_fn(carry)
            stats = jax.device_get(stats)
            if not bool(stats.finite):
                raise Diverged(
                    f"training diverged in episode {len(rows) + 1} (NaN or infinite loss or Q); "
                    f"the last good checkpoint ({saved_at} episodes) is kept in {out}"
                )
            carry = new_carry
            row = {
                "episode": len(rows) + 1,
                "steps": int(carry.steps),
                "updates": int(carry.agent.updates),
                "reward": float(stats.reward),
                "avg_reward": 0.0,
                "q0": float(stats.q0),
                "paper_criterion": False,
                "success": bool(stats.success),
                "wall_s": round(time.perf_counter() - wall0, 3),
            }
            rows.append(row)
            row["avg_reward"], row["paper_criterion"] = _paper_criterion(rows, cfg)
            write_progress(out / "progress.csv", rows)
            if on_episode:
                on_episode(row)
            stopped = stop_rule(row)
            if stopped or interrupted() or len(rows) % cfg.checkpoint_every == 0 or len(rows) >= cfg.max_episodes:
                save(carry, rows)
                saved_at = len(rows)
            if stopped:
                return RunResult(out, rows, stopped)
            if interrupted():
                return RunResult(out, rows, "interrupted")
    return RunResult(out, rows, "max_episodes")


def _train_seed_in_process(args):
    cfg_text, out, resume = args
    import tomllib

    from invpend.config import from_dict

    cfg = from_dict(tomllib.loads(cfg_text))
    result = train(cfg, Path(out), resume=resume)
    return result.stopped_by


def train_seeds(cfg: TrainConfig, seeds: list[int], out: Path, resume: bool = False, workers: int | None = None,
                on_progress=None):
    """Train several seeds, each into ``out/seed-N``, in parallel processes (one per core by default).

    Each process runs the same compiled program as a single-seed run, so a seed's numbers are the
    same as when it is trained alone.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    workers = workers or min(len(seeds), os.cpu_count() or 1)
    if workers == 1:  # no process to start: train here, one seed after another
        results = {}
        for s in seeds:
            results[s] = train(cfg.replace(seed=s), out / f"seed-{s}", resume=resume)
            if on_progress:
                on_progress(s, results[s].stopped_by)
        return results
    jobs = [(to_toml(cfg.replace(seed=s)), str(out / f"seed-{s}"), resume) for s in seeds]
    ctx = mp.get_context("spawn")
    env_before = os.environ.get("XLA_FLAGS")
    os.environ.setdefault("XLA_FLAGS", SINGLE_THREAD_XLA)  # workers inherit it before importing jax
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_train_seed_in_process, job): seed for job, seed in zip(jobs, seeds)}
            results = {}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                if on_progress:
                    on_progress(futures[fut], results[futures[fut]])
    finally:
        if env_before is None:
            os.environ.pop("XLA_FLAGS", None)
    return {s: RunResult(out / f"seed-{s}", read_progress(out / f"seed-{s}" / "progress.csv"), results[s]) for s in seeds}


def load_run_config(run_dir: Path) -> TrainConfig:
    path = Path(run_dir) / "config.toml"
    if not path.is_file():
        raise checkpoint.CheckpointError(f"{run_dir} has no config.toml: not a training run folder")
    return load_toml(path)
