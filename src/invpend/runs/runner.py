"""Training runs: the loop between compiled episodes, a run's start and resume, and its configuration.

A run's folder holds ``config.toml`` (the whole resolved configuration), ``progress.csv`` (one row
per episode: :data:`invpend.runs.progress.PROGRESS`), ``checkpoint.npz`` and the trained actor (``policy.npz`` with
``policy.json``, :mod:`invpend.controllers.policy`): the last one, or with ``eval_every`` the best-scoring
one on the validation suite, beside ``last-policy`` and ``first-success-policy`` (:mod:`invpend.runs.keeping`). A
run of several seeds has one such folder per seed, ``seed-N`` (:func:`find_runs`; :mod:`invpend.runs.pool` trains
them). How a run stops is :mod:`invpend.runs.stopping`'s.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from invpend._jax import float64, jax
from invpend.controllers.policy import POLICY, PolicyController, load_policy
from invpend.errors import CheckpointError, UsageError, WriteError, shown
from invpend.host.files import atomic_write, remove_leftovers
from invpend.host.xla import compilation_cache_during_run
from invpend.runs import checkpoint, logs
from invpend.runs.config_file import provenance_toml, same_config, to_toml
from invpend.runs.display import check_display, shown_while_training
from invpend.runs.folders import (
    find_runs,
    free_run_folder,
    load_run_config,
    make_config,
    new_run_folder,
    resumed_run,
)
from invpend.runs.keeping import KEPT, KeptPolicies, compiled
from invpend.runs.progress import append_progress, paper_averages, write_progress
from invpend.runs.stopping import Diverged, RunStatus, StopRule, interrupt_flag
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry, make_episode_fn, make_true_q0, policy_params

__all__ = ["Diverged", "RunResult", "RunStatus", "find_runs", "free_run_folder", "load_run_config", "make_config",
           "new_run_folder", "resumed_run", "train", "warmup_controller"]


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
    def first_controller(self) -> int | None:
        """The first episode whose policy held the validation suite (:mod:`invpend.training.validation`): episodes to
        a controller; None where none did, or the run never scored one."""
        return next((r["episode"] for r in self.rows if r.get("controller")), None)

    @property
    def first_paper(self) -> int | None:
        """The first episode at which the windowed paper criterion held (the MathWorks example's average)."""
        return next((r["episode"] for r in self.rows if r["paper_criterion"]), None)

    @property
    def first_paper_cumulative(self) -> int | None:
        """The first episode at which the paper's criterion held on its own, cumulative average."""
        return next((r["episode"] for r in self.rows if r["paper_criterion_cumulative"]), None)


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
    _create_run_folder(out, f"{config_text}\n{provenance_toml()}")
    return template, [], kept


def _create_run_folder(out: Path, record: str) -> None:
    """``out`` made at once with its ``config.toml``: a folder beside it, renamed into place, so that a kill leaves
    the run's folder with its configuration or no folder at all. An empty ``out`` is replaced; one that holds other
    files takes the configuration beside them."""
    if out.is_dir() and any(out.iterdir()):
        atomic_write(out / "config.toml", lambda f: f.write(record.encode()))
        return
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    except OSError as e:
        raise WriteError(f"cannot create the run folder {out}: {e.strerror}", e.errno) from None
    try:
        atomic_write(staging / "config.toml", lambda f: f.write(record.encode()))
        os.rename(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _record_budget(path: Path, max_episodes: int) -> None:
    """``config.toml`` with the run's episode budget: a resumed run may extend it (its other values, and the
    provenance of the run's start, stay as they were)."""
    text = path.read_text()
    new = re.sub(r"(?m)^max_episodes = \d+$", f"max_episodes = {max_episodes}", text, count=1)
    if new != text:
        atomic_write(path, lambda f: f.write(new.encode()))


@float64
def train(config: TrainConfig | str | None = None, out: str | Path | None = None, resume: bool = False,
          callback: Callable[[dict], bool | None] | None = None, tensorboard: bool = False,
          compilation_cache: bool = True, progress_bar: bool = False, verbose: int = 0) -> RunResult:
    """Train one seed into the run folder ``out``; with ``resume``, continue the run there from its checkpoint.

    Example::

        run = invpend.train("efficient", "runs/quick")
        policy = run.policy()

    :param config: the run's :class:`~invpend.training.config.TrainConfig` (:func:`invpend.make_config` builds one
        from a preset), or a preset's name for improved DDPG on it; None: with ``resume``, the run's own (its
        ``config.toml``), else the paper preset
    :param out: a new or empty folder (default: ``runs/AGENT-N``, the first N free); with ``resume``, the run's
    :param callback: called with each episode's progress row (:data:`PROGRESS`) once it is written; returning
        False stops the run after that episode, checkpointed (:attr:`RunStatus.STOPPED`), as a Stable-Baselines3
        callback does. It runs inside the run's float64 scope (:mod:`invpend._jax`).
    :param tensorboard: also write each episode's row as TensorBoard scalars into ``out/tensorboard``
        (:mod:`invpend.runs.logs`; the ``logs`` extra)
    :param compilation_cache: keep the run's compiled programs in the command line's cache folder, so that the next
        run starts in seconds (:func:`invpend.host.xla.compilation_cache_during_run`): for the run only, JAX's
        configuration restored after it; a cache of the caller's own is used as it is. False: none
    :param progress_bar: show a bar of the episodes on stderr, as ``invpend train`` does (SB3's ``progress_bar``)
    :param verbose: 1: a line on stderr at the start, at each evaluation of the validation suite and at the end
        (SB3's ``verbose``); 0: silent
    :return: the run: its folder, its rows, how it ended, and :meth:`RunResult.policy`
    """
    _check_call(out, resume, callback, compilation_cache)
    check_display(progress_bar, verbose)
    cfg = load_run_config(Path(out)) if config is None and resume and out is not None else _config(config)
    if out is None:
        out = free_run_folder(Path("runs"), cfg.agent)
    started = time.perf_counter()  # the run's clock covers its set-up and every compilation
    out = Path(out)
    if not resume and (out / "checkpoint.npz").exists():
        raise UsageError(f"{out} holds a run already: resume=True continues it, or give another folder")
    if tensorboard:
        logs.check_available()
    config_text = to_toml(cfg)
    with compilation_cache_during_run(compilation_cache):
        carry, rows, kept = _start(cfg, out, config_text, resume)
        write_progress(out / "progress.csv", rows)
        with logs.board_of(out, rows, tensorboard) as board, \
                shown_while_training(cfg, progress_bar, verbose, callback) as on_episode:
            result = _train_loop(cfg, out, config_text, carry, rows, kept, started, on_episode, board)
    if verbose:
        print(f"stopped by {result.stopped_by} after {len(result.rows)} episodes: {out}", file=sys.stderr)
    return result


def _check_call(out: object, resume: bool, callback: object, compilation_cache: object = True) -> None:
    """:func:`train`'s arguments checked before any work, as the command line checks its flags."""
    for name, value in (("resume", resume), ("compilation_cache", compilation_cache)):
        if not isinstance(value, bool):
            raise TypeError(f"{name} must be True or False, got {shown(value)}")
    if out is not None and not isinstance(out, (str, Path)):
        raise TypeError(f"out must be a folder's path (str or Path), got {type(out).__name__}")
    if callback is not None and not callable(callback):
        sb3 = hasattr(callback, "on_step") or hasattr(callback, "_on_step")
        raise TypeError("callback must be a function of each episode's progress row (return False to stop)"
                        + (": a Stable-Baselines3 callback object is not one; wrap what it does in a function"
                           if sb3 else f", got {type(callback).__name__}"))
    if callback is not None:
        import inspect

        try:
            inspect.signature(callback).bind({})
        except TypeError:  # SB3's callback(locals, globals), say: refused now, not after a compile and an episode
            raise TypeError(f"callback {getattr(callback, '__name__', callback)!r} must take one argument, each "
                            f"episode's progress row (a dict): callback(row)") from None
        except ValueError:  # a builtin without a signature: called as it is
            pass
    if out is None:
        if resume:
            raise UsageError("resume=True continues the run in out: name its folder")
        return
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"cannot train into {folder}: it is a file")
    if resume and not (folder / "config.toml").is_file():
        raise UsageError(f"resume=True continues a run, and {folder} holds none (no config.toml)")


def _train_loop(cfg: TrainConfig, out: Path, config_text: str, carry: Any, rows: list[dict], kept: dict,
                started: float, callback: Callable[[dict], bool | None] | None,
                board: logs.TensorBoardLog | None) -> RunResult:
    episode_fn = jax.jit(make_episode_fn(cfg, warmup=warmup_controller(cfg)))
    # compiled only if some episode will call it
    true_q0_fn: Any = compiled(make_true_q0(cfg), carry.agent) if cfg.max_episodes >= cfg.true_q0_every else None
    policies = KeptPolicies(cfg, out, rows, kept)
    wall0 = started - (rows[-1]["wall_s"] if rows else 0.0)
    stop_rule = StopRule(cfg)
    stopped = stop_rule(rows) or _step_budget_spent(cfg, rows)
    if stopped or len(rows) >= cfg.max_episodes:
        return RunResult(out, rows, RunStatus(stopped or RunStatus.MAX_EPISODES))
    saved_at = len(rows)
    solved = any(r["success"] for r in rows)  # the curriculum's switch and the first success both read it
    with interrupt_flag() as interrupted:
        while len(rows) < cfg.max_episodes:
            new_carry, stats = episode_fn(carry, cfg.randomize_from == "start" or solved)
            stats = jax.device_get(stats)
            if not bool(stats.finite):
                raise Diverged(
                    f"training diverged in episode {len(rows) + 1} (NaN or infinite loss or Q); "
                    f"the last good checkpoint ({saved_at} episodes) is kept in {out}"
                )
            carry = new_carry
            first_success = bool(stats.success) and not solved
            solved = solved or first_success
            row = _row(cfg, len(rows) + 1, carry, stats, true_q0_fn, policies, first_success, wall0)
            rows.append(row)
            row.update(paper_averages(rows, cfg))
            append_progress(out / "progress.csv", row)
            if board is not None:
                board.write(row)
            halted = callback is not None and callback(row) is False
            stopped = RunStatus.STOPPED if halted else stop_rule(rows) or _step_budget_spent(cfg, rows)
            if stopped or interrupted() or len(rows) % cfg.checkpoint_every == 0 or len(rows) >= cfg.max_episodes:
                policies.save(carry, config_text)
                saved_at = len(rows)
            if stopped:
                return RunResult(out, rows, RunStatus(stopped))
            if interrupted():
                return RunResult(out, rows, RunStatus.INTERRUPTED)
    return RunResult(out, rows, RunStatus.MAX_EPISODES)


def _step_budget_spent(cfg: TrainConfig, rows: list[dict]) -> str | None:
    """:attr:`RunStatus.MAX_STEPS` once the run's environment steps reach its ``total_steps`` (SB3's
    ``total_timesteps``; the episode under way is finished first)."""
    spent = cfg.total_steps and rows and rows[-1]["steps"] >= cfg.total_steps
    return RunStatus.MAX_STEPS if spent else None


def _row(cfg: TrainConfig, episode: int, carry: Any, stats: Any, true_q0_fn: Any, policies: KeptPolicies,
         first_success: bool, wall0: float) -> dict:
    """An episode's row of ``progress.csv``, but for the paper's averages over the rows so far."""
    true_q0 = q0_hanging = None
    if episode % cfg.true_q0_every == 0:
        true_q0, q0_hanging = (float(v) for v in jax.device_get(true_q0_fn(carry.agent)))
    return {
        "episode": episode,
        "steps": int(carry.steps),
        "updates": int(carry.agent.updates),
        "reward": float(stats.reward),
        "q0": float(stats.q0),
        "success": bool(stats.success),
        "true_q0": true_q0,
        "q0_hanging": q0_hanging,
        **policies.after_episode(episode, policy_params(cfg, carry), bool(stats.success), first_success),
        "wall_s": round(time.perf_counter() - wall0, 3),
        "length": int(stats.length),
        **{name: _finite_or_none(value) for name, value in stats.losses.items()},
    }


def warmup_controller(cfg: TrainConfig) -> Any:
    """The classical controller that acts in a run's warm-up (:attr:`TrainConfig.warmup`), designed for its nominal
    plant; None for 'uniform'. The compiled episode takes it (:func:`invpend.training.episode.make_episode_fn`)."""
    if cfg.warmup == "uniform":
        return None
    from invpend.controllers.registry import make_controller

    return make_controller(cfg.warmup, cfg.plant)


def _finite_or_none(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _config(config: object) -> TrainConfig:
    if config is None:
        return make_config()
    if isinstance(config, TrainConfig):
        return config
    if isinstance(config, str):
        return make_config(preset=config)
    raise TypeError(f"config must be a TrainConfig, a preset's name or None, got {type(config).__name__}")
