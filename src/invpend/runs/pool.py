"""Several seeds at once: a pool of spawned worker processes, each with one XLA thread (the default; Ray is
:mod:`invpend.runs.sweep`'s)."""

from __future__ import annotations

import multiprocessing as mp
import os
import tomllib
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from invpend.host.xla import worker_flags, worker_initializer
from invpend.runs.config_file import from_dict, to_toml
from invpend.runs.progress import read_progress
from invpend.runs.runner import RunResult, train
from invpend.runs.stopping import RunStatus
from invpend.training.config import TrainConfig

__all__ = ["in_processes", "train_seeds"]


def _train_seed_in_process(args: tuple[str, str, bool, bool]) -> RunStatus:
    cfg_text, out, resume, tensorboard = args
    cfg = from_dict(tomllib.loads(cfg_text))
    result = train(cfg, Path(out), resume=resume, tensorboard=tensorboard)
    return result.stopped_by


def in_processes(function: Callable[[Any], Any], tasks: list, workers: int) -> Iterator[tuple[int, Any]]:
    """Run ``function(task)`` for each task in a pool of ``workers`` spawned processes, each with one XLA
    thread and ending with this process; yields (task index, result) as each finishes."""
    before = os.environ.get("XLA_FLAGS")
    os.environ["XLA_FLAGS"] = worker_flags()  # spawned workers read it before importing JAX
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                 initializer=worker_initializer) as pool:
            futures = {pool.submit(function, t): i for i, t in enumerate(tasks)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
    finally:
        if before is None:
            os.environ.pop("XLA_FLAGS", None)


def train_seeds(cfg: TrainConfig, seeds: list[int], out: Path, resume: bool = False, workers: int | None = None,
                on_progress: Callable[[int, RunStatus], None] | None = None,
                tensorboard: bool = False) -> dict[int, RunResult]:
    """Train several seeds, each into ``out/seed-N``, in parallel processes (one per core by default).

    Each process runs the same compiled program as a single-seed run, so a seed's numbers are the
    same as when it is trained alone.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    workers = workers or min(len(seeds), os.cpu_count() or 1)
    if workers == 1:  # no process to start: train here, one seed after another
        results = {}
        for s in seeds:
            results[s] = train(cfg.replace(seed=s), out / f"seed-{s}", resume=resume, tensorboard=tensorboard)
            if on_progress:
                on_progress(s, results[s].stopped_by)
        return results
    jobs = [(to_toml(cfg.replace(seed=s)), str(out / f"seed-{s}"), resume, tensorboard) for s in seeds]
    stopped: dict[int, RunStatus] = {}
    for i, stopped_by in in_processes(_train_seed_in_process, jobs, workers):
        stopped[seeds[i]] = stopped_by
        if on_progress:
            on_progress(seeds[i], stopped_by)
    return {s: RunResult(out / f"seed-{s}", read_progress(out / f"seed-{s}" / "progress.csv"), stopped[s])
            for s in seeds}
