"""Training runs: the loop between compiled episodes, its files, and several seeds at once.

A run's folder holds ``config.toml`` (the whole resolved configuration), ``progress.csv`` (one row
per episode: :data:`PROGRESS`), ``checkpoint.npz`` and the trained actor (``policy.npz`` with
``policy.json``, :mod:`invpend.controllers.policy`): the last one, or with ``eval_every`` the best-scoring
one on the validation suite, beside ``last-policy`` and ``first-success-policy``. A run of several seeds
has one such folder per seed, ``seed-N`` (:func:`find_runs`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import multiprocessing as mp
import os
import re
import signal
import threading
import time
import tomllib
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from enum import StrEnum
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np

from invpend._jax import float64, jax
from invpend.controllers.policy import POLICY, PolicyController, load_policy, save_policy
from invpend.errors import CheckpointError, UsageError
from invpend.host.files import atomic_write, remove_leftovers, seed_folders
from invpend.host.xla import worker_flags, worker_initializer
from invpend.runs import checkpoint, logs
from invpend.runs.config_file import from_dict, load_toml, provenance_toml, resolve, same_config, to_toml
from invpend.training import validation
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry, make_episode_fn, make_true_q0, policy_params

PROGRESS = {
    "episode": int, "steps": int, "updates": int, "reward": float, "avg_reward": float, "q0": float,
    "paper_criterion": bool, "success": bool, "wall_s": float, "mean_reward": float,
    "paper_criterion_cumulative": bool, "true_q0": float, "q0_hanging": float, "eval_score": float,
    "eval_held": int, "length": int, "critic_loss": float, "actor_loss": float, "q_mean": float, "alpha": float,
}
"""The columns of ``progress.csv`` and their types, in order: the episode number (from 1), environment steps
and gradient updates so far, the episode's reward, its average over the last ``paper_window`` episodes
(the MathWorks example's), Episode Q0 (the critic at the episode's start), whether the windowed paper
criterion holds, whether the deterministic success check passed, the wall time since the run began (its
set-up and every compilation included; a resumed run adds its own), the
mean reward over all episodes so far (the paper's own average), whether the paper's criterion holds on
that, and, every ``true_q0_every`` episodes (empty otherwise), the true discounted return of the
deterministic episode from hanging beside the critic's estimate there, and, where the policy was scored on
the validation suite (every ``eval_every`` episodes and at the first success), its score and how many of
the suite's episodes it held (:mod:`invpend.training.validation`); then the episode's length in steps, and the
means over its gradient updates of the critics' loss, the actor's loss and the minibatches' mean Q (empty in an
episode that learned nothing), and for SAC the entropy temperature alpha (empty for the other agents)."""

KEPT = {"best": POLICY, "first_success": "first-success-policy"}
"""The policies a scored run keeps besides its last (``last-policy``), and their file names."""


class RunStatus(StrEnum):
    """How a run ended. ``results.csv`` writes the value; a failed run's is followed by ``": "`` and the reason."""

    SUCCESS = "success"
    """Stopped by its stop rule: the first behavioural success, or the patience after it."""
    PAPER = "paper"
    """Stopped by the paper's average-reward criterion."""
    MAX_EPISODES = "max_episodes"
    INTERRUPTED = "interrupted"
    """Ctrl-C or SIGTERM: checkpointed, to be resumed."""
    STOPPED = "stopped"
    """Its callback returned False: checkpointed, to be resumed."""
    DIVERGED = "diverged"
    FAILED = "failed"
    """Could not run (a bad configuration, a corrupt checkpoint)."""

    @classmethod
    def of(cls, text: str) -> RunStatus:
        """The status a ``results.csv`` value records (``"failed: reason"`` is FAILED)."""
        return cls.FAILED if text.startswith(f"{cls.FAILED.value}:") else cls(text)

    @property
    def finished(self) -> bool:
        """The run trained to its end (its numbers count), as opposed to interrupted, diverged or failed."""
        return self in (RunStatus.SUCCESS, RunStatus.PAPER, RunStatus.MAX_EPISODES)


class Diverged(RuntimeError):
    """A loss or Q value became NaN or infinite; the last good checkpoint is kept."""


@dataclass
class RunResult:
    """A training run: its folder, its progress rows (:data:`PROGRESS`) and how it ended."""

    out: Path
    rows: list[dict]
    stopped_by: RunStatus

    def policy(self, name: str = POLICY) -> PolicyController:
        """The run's policy (:func:`invpend.controllers.policy.load_policy`): by default the one it gives, the best
        scored one where it scores its policies; ``name`` picks another it keeps (``last-policy``)."""
        return load_policy(self.out, name)

    @property
    def first_success(self) -> int | None:
        return next((r["episode"] for r in self.rows if r["success"]), None)

    @property
    def first_paper(self) -> int | None:
        """The first episode at which the windowed paper criterion held (the MathWorks example's average)."""
        return next((r["episode"] for r in self.rows if r["paper_criterion"]), None)

    @property
    def first_paper_cumulative(self) -> int | None:
        """The first episode at which the paper's criterion held on its own, cumulative average."""
        return next((r["episode"] for r in self.rows if r["paper_criterion_cumulative"]), None)


def _format(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _progress_line(row: dict) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_format(row.get(c)) for c in PROGRESS])
    return buf.getvalue()


def write_progress(path: Path, rows: list[dict]) -> None:
    """The whole of ``progress.csv``, written atomically (at the start of a run, from the checkpoint's rows)."""
    text = ",".join(PROGRESS) + "\n" + "".join(_progress_line(r) for r in rows)
    # No fsync: the file is rebuilt from the checkpoint's rows whenever a run starts or resumes.
    atomic_write(path, lambda f: f.write(text.encode()), durable=False)


def append_progress(path: Path, row: dict) -> None:
    """One more row of ``progress.csv`` (after each episode). A kill can cut the last line short; the next
    start rewrites the file from the checkpoint, whose rows are the truth."""
    with open(path, "a") as f:
        f.write(_progress_line(row))


def _parse(kind: type, text: str) -> object:
    if text == "":
        return None
    return text == "1" if kind is bool else kind(text)


def read_progress(path: Path) -> list[dict]:
    """The rows of ``progress.csv``; a column that a file written before it existed lacks reads as empty."""
    with open(path, newline="") as f:
        return [{c: _parse(kind, r.get(c) or "") for c, kind in PROGRESS.items()} for r in csv.DictReader(f)]


class _interrupt_flag:
    """Within the block, Ctrl-C (SIGINT) or SIGTERM only raises a flag; the loop saves at the end of the
    episode under way and stops. An exception at an arbitrary line could leave the carry one episode
    ahead of the progress rows it would be saved with."""

    def __enter__(self) -> Callable[[], bool]:
        self._flag = False
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._raise_flag)
        return lambda: self._flag

    def _raise_flag(self, signum: int, frame: object) -> None:
        self._flag = True

    def __exit__(self, *exc: object) -> Literal[False]:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def _paper_averages(rows: list[dict], cfg: TrainConfig) -> dict:
    """The windowed and the cumulative average rewards and whether each meets the paper's threshold."""
    window = float(np.mean([r["reward"] for r in rows[-cfg.paper_window:]]))
    cumulative = float(np.mean([r["reward"] for r in rows]))
    return {"avg_reward": window, "paper_criterion": window >= cfg.paper_threshold, "mean_reward": cumulative,
            "paper_criterion_cumulative": cumulative >= cfg.paper_threshold}


def _patience_spent(rows: list[dict], patience: int) -> bool:
    """Whether ``patience`` evaluations have passed since the first success without a better score."""
    best = since = None
    for r in rows:
        score = r.get("eval_score")
        if score is not None:
            improved = best is None or score > best
            best = score if improved else best
            if since is not None:
                since = 0 if improved else since + 1
        if since is None and r["success"]:
            since = 0
    return since is not None and since >= patience


def _stop_column(cfg: TrainConfig) -> str | None:
    """The progress column that ends a run under its stop rule."""
    if cfg.stop == "paper":
        return "paper_criterion_cumulative" if cfg.paper_average == "cumulative" else "paper_criterion"
    return "success" if cfg.stop == "success" else None


def _start(cfg: TrainConfig, out: Path, config_text: str, resume: bool) -> tuple[Any, list[dict], dict]:
    """The carry, progress rows and kept policies (:data:`KEPT`) a run starts from: its checkpoint's when
    resuming, else fresh."""
    template = init_carry(cfg)
    kept = {name: policy_params(cfg, template) for name in KEPT}
    if resume and (out / "checkpoint.npz").exists():
        remove_leftovers(out)  # a kill mid-write left them; the files they were to replace are whole
        carry, meta, stored = checkpoint.load(out / "checkpoint.npz", template, kept)
        if not same_config(meta.get("config", ""), config_text, but=("max_episodes",)):
            raise CheckpointError(f"checkpoint in {out} was written with another configuration")
        _record_budget(out / "config.toml", cfg.max_episodes)
        return carry, meta["rows"], stored or kept
    record = f"{config_text}\n{provenance_toml()}"
    atomic_write(out / "config.toml", lambda f: f.write(record.encode()))
    return template, [], kept


def _record_budget(path: Path, max_episodes: int) -> None:
    """``config.toml`` with the run's episode budget: a resumed run may extend it (its other values, and the
    provenance of the run's start, stay as they were)."""
    text = path.read_text()
    new = re.sub(r"(?m)^max_episodes = \d+$", f"max_episodes = {max_episodes}", text, count=1)
    if new != text:
        atomic_write(path, lambda f: f.write(new.encode()))


def _compiled(function: Callable, *example: Any) -> Any:
    """``function`` compiled now for arguments shaped like ``example``: a run pays for compiling what it calls
    only every few episodes at its start, not in the middle of its episodes."""
    return jax.jit(function).lower(*example).compile()


class _Policies:
    """Which policies a run keeps and writes. Without ``eval_every``: the last. With it, each policy scored
    on the validation suite that beats every earlier score becomes the best (``policy``); the last and the
    first successful one are written beside it. The kept ones live in the checkpoint, so a resumed run
    keeps the same."""

    def __init__(self, cfg: TrainConfig, out: Path, rows: list[dict], kept: dict):
        self.cfg, self.out, self.rows, self.kept = cfg, out, rows, kept
        self.suite = _compiled(validation.make_validation(cfg), kept["best"]) if cfg.eval_every else None
        self.track_limits = validation.track_limits(cfg)

    def best_score(self) -> float | None:
        return max((r["eval_score"] for r in self.rows if r.get("eval_score") is not None), default=None)

    def after_episode(self, episode: int, actor: Any, first_success: bool) -> dict:
        """Score ``actor`` if it is due (every ``eval_every`` episodes and at the first success) and keep it
        as it deserves; the row's ``eval_score`` and ``eval_held``."""
        result: dict[str, float | int | None] = {"eval_score": None, "eval_held": None}
        if self.suite is not None and (episode % self.cfg.eval_every == 0 or first_success):
            previous = self.best_score()
            score, held = validation.score(self.suite(actor), self.track_limits)
            if previous is None or score > previous:
                self.kept["best"] = actor
            result = {"eval_score": score, "eval_held": held}
        if first_success:
            self.kept["first_success"] = actor
        return result

    def save(self, carry: Any, config_text: str) -> None:
        cfg, scored = self.cfg, self.suite is not None
        checkpoint.save(self.out / "checkpoint.npz", carry, {"config": config_text, "rows": self.rows},
                        self.kept if scored else None)
        last = jax.device_get(policy_params(cfg, carry))
        write = partial(save_policy, self.out, cfg.agent, cfg.plant.force_limit,
                        past_commands=cfg.agent_config.past_commands,
                        estimates_velocities=cfg.estimates_velocities, rig=rig_record(cfg))
        if not scored:
            write(last)
            return
        write(last, name="last-policy")
        if any(r["success"] for r in self.rows):
            write(jax.device_get(self.kept["first_success"]), name=KEPT["first_success"])
        write(jax.device_get(self.kept["best"]) if self.best_score() is not None else last)


@float64
def train(config: TrainConfig | str = "paper", out: str | Path | None = None, resume: bool = False,
          callback: Callable[[dict], bool | None] | None = None, tensorboard: bool = False) -> RunResult:
    """Train one seed into the run folder ``out``; with ``resume``, continue the run there from its checkpoint.

    Example::

        run = invpend.train("efficient", "runs/quick")
        policy = run.policy()

    :param config: the run's :class:`~invpend.training.config.TrainConfig` (:func:`invpend.make_config` builds one
        from a preset), or a preset's name for improved DDPG on it
    :param out: a new or empty folder (default: ``runs/AGENT-N``, the first N free); with ``resume``, the run's
    :param callback: called with each episode's progress row (:data:`PROGRESS`) once it is written; returning
        False stops the run after that episode, checkpointed (:attr:`RunStatus.STOPPED`), as a Stable-Baselines3
        callback does. It runs inside the run's float64 scope (:mod:`invpend._jax`).
    :param tensorboard: also write each episode's row as TensorBoard scalars into ``out/tensorboard``
        (:mod:`invpend.runs.logs`; the ``logs`` extra)
    :return: the run: its folder, its rows, how it ended, and :meth:`RunResult.policy`
    """
    cfg = _config(config)
    if out is None:
        if resume:
            raise UsageError("resume=True continues the run in out: name its folder")
        out = free_run_folder(Path("runs"), cfg.agent)
    started = time.perf_counter()  # the run's clock covers its set-up and every compilation
    out = Path(out)
    if not resume and (out / "checkpoint.npz").exists():
        raise UsageError(f"{out} holds a run already: resume=True continues it, or give another folder")
    out.mkdir(parents=True, exist_ok=True)
    if tensorboard:
        logs.check_available()
    config_text = to_toml(cfg)
    carry, rows, kept = _start(cfg, out, config_text, resume)
    write_progress(out / "progress.csv", rows)
    board = logs.TensorBoardLog(out, rows) if tensorboard else None
    try:
        return _train_loop(cfg, out, config_text, carry, rows, kept, started, callback, board)
    finally:
        if board is not None:
            board.close()


def _train_loop(cfg: TrainConfig, out: Path, config_text: str, carry: Any, rows: list[dict], kept: dict,
                started: float, callback: Callable[[dict], bool | None] | None,
                board: logs.TensorBoardLog | None) -> RunResult:
    episode_fn = jax.jit(make_episode_fn(cfg))
    # compiled only if some episode will call it
    true_q0_fn: Any = _compiled(make_true_q0(cfg), carry.agent) if cfg.max_episodes >= cfg.true_q0_every else None
    policies = _Policies(cfg, out, rows, kept)
    wall0 = started - (rows[-1]["wall_s"] if rows else 0.0)
    stop_column = _stop_column(cfg)

    def stop_rule() -> str | None:
        if cfg.patience:
            return "success" if _patience_spent(rows, cfg.patience) else None
        return cfg.stop if stop_column and rows[-1][stop_column] else None

    stopped = stop_rule() if rows else None
    if stopped or len(rows) >= cfg.max_episodes:
        return RunResult(out, rows, RunStatus(stopped or RunStatus.MAX_EPISODES))
    saved_at = len(rows)
    solved = any(r["success"] for r in rows)  # the curriculum's switch and the first success both read it
    with _interrupt_flag() as interrupted:
        while len(rows) < cfg.max_episodes:
            new_carry, stats = episode_fn(carry, cfg.randomize_from == "start" or solved)
            stats = jax.device_get(stats)
            if not bool(stats.finite):
                raise Diverged(
                    f"training diverged in episode {len(rows) + 1} (NaN or infinite loss or Q); "
                    f"the last good checkpoint ({saved_at} episodes) is kept in {out}"
                )
            carry = new_carry
            episode = len(rows) + 1
            first_success = bool(stats.success) and not solved
            solved = solved or first_success
            true_q0 = q0_hanging = None
            if episode % cfg.true_q0_every == 0:
                true_q0, q0_hanging = (float(v) for v in jax.device_get(true_q0_fn(carry.agent)))
            row = {
                "episode": episode,
                "steps": int(carry.steps),
                "updates": int(carry.agent.updates),
                "reward": float(stats.reward),
                "q0": float(stats.q0),
                "success": bool(stats.success),
                "true_q0": true_q0,
                "q0_hanging": q0_hanging,
                **policies.after_episode(episode, policy_params(cfg, carry), first_success),
                "wall_s": round(time.perf_counter() - wall0, 3),
                "length": int(stats.length),
                **{name: _finite_or_none(value) for name, value in stats.losses.items()},
            }
            rows.append(row)
            row.update(_paper_averages(rows, cfg))
            append_progress(out / "progress.csv", row)
            if board is not None:
                board.write(row)
            halted = callback is not None and callback(row) is False
            stopped = RunStatus.STOPPED if halted else stop_rule()
            if stopped or interrupted() or len(rows) % cfg.checkpoint_every == 0 or len(rows) >= cfg.max_episodes:
                policies.save(carry, config_text)
                saved_at = len(rows)
            if stopped:
                return RunResult(out, rows, RunStatus(stopped))
            if interrupted():
                return RunResult(out, rows, RunStatus.INTERRUPTED)
    return RunResult(out, rows, RunStatus.MAX_EPISODES)


def _finite_or_none(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _config(config: object) -> TrainConfig:
    if isinstance(config, TrainConfig):
        return config
    if isinstance(config, str):
        return make_config(preset=config)
    raise UsageError(f"config must be a TrainConfig or a preset's name, got {config!r}")


def make_config(agent: str = "improved-ddpg", preset: str = "paper", rig: str | Path | None = None,
                **values: Any) -> TrainConfig:
    """A run's configuration as ``invpend train`` builds it: the agent's defaults, then the preset, then the rig file
    (its plant nominal, and with ``randomize`` its identified intervals drawn), then ``values``, the configuration's
    own fields (``max_episodes=50``, ``seed=3``); :meth:`TrainConfig.replace` changes it further.

    :param agent: ddpg, improved-ddpg, td3 or sac (:data:`invpend.agents.AGENTS`)
    :param preset: paper, fast, efficient or hardware (:data:`invpend.training.presets.PRESETS`)
    """
    unknown = sorted(set(values) - {f.name for f in dataclasses.fields(TrainConfig)})
    if unknown:
        raise UsageError(f"TrainConfig has no field {unknown[0]!r}")
    return resolve(agent, preset, rig=rig, **values)


def free_run_folder(parent: Path, stem: str) -> Path:
    """A new run folder ``parent/STEM-N``, the first N from 1 not yet taken."""
    n = 1
    while (Path(parent) / f"{stem}-{n}").exists():
        n += 1
    return new_run_folder(Path(parent) / f"{stem}-{n}")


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


def load_run_config(run_dir: Path) -> TrainConfig:
    path = Path(run_dir) / "config.toml"
    if not path.is_file():
        raise CheckpointError(f"{run_dir} has no config.toml: not a training run folder")
    return load_toml(path)


def find_runs(folder: Path) -> tuple[TrainConfig, list[int] | None]:
    """The configuration of the run in ``folder`` and its seeds: the ``seed-N`` folders of a run of several
    seeds, or None for a single run (its seed is in the configuration)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UsageError(f"{folder}: no such run folder")
    seed_dirs = seed_folders(folder)
    if seed_dirs:
        return load_run_config(seed_dirs[0]), [int(p.name.split("-", 1)[1]) for p in seed_dirs]
    return load_run_config(folder), None


def rig_record(cfg: TrainConfig) -> dict | None:
    """What a policy file records of the rig it was trained for: the rig file and its plant (None without one)."""
    if not cfg.rig:
        return None
    return {"file": cfg.rig, "plant": {k: v for k, v in dataclasses.asdict(cfg.plant).items()
                                       if not (isinstance(v, float) and math.isinf(v))}}


def new_run_folder(folder: Path) -> Path:
    """Create ``folder`` for a new run; it must not hold anything yet."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"cannot make the run folder {folder}: it is a file")
    if folder.exists() and any(folder.iterdir()):
        raise UsageError(f"{folder} is not empty: use --resume {folder} to continue it, or another --out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create {folder}: {e.strerror}") from None
    return folder
