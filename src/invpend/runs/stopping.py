"""How a run ends: its status (:class:`RunStatus`), its stop rule between episodes (:class:`StopRule`: the first
controller, the first success, the paper's criterion, the patience after either), and Ctrl-C or SIGTERM taken at an
episode's boundary (:class:`interrupt_flag`)."""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from enum import StrEnum
from typing import Literal

from invpend.training.config import TrainConfig

__all__ = ["Diverged", "RunStatus", "StopRule", "interrupt_flag", "patience_spent", "rank"]


class RunStatus(StrEnum):
    """How a run ended. ``results.csv`` writes the value; a failed run's is followed by ``": "`` and the reason."""

    CONTROLLER = "controller"
    """Stopped at a policy that holds the validation suite (``stop = "controller"``)."""
    SUCCESS = "success"
    """Stopped at the first behavioural success, or the patience after it (``stop = "first-success"``)."""
    PAPER = "paper"
    """Stopped by the paper's average-reward criterion."""
    MAX_EPISODES = "max_episodes"
    MAX_STEPS = "max_steps"
    """Its environment steps reached ``total_steps``."""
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
        return self in (RunStatus.CONTROLLER, RunStatus.SUCCESS, RunStatus.PAPER, RunStatus.MAX_EPISODES,
                        RunStatus.MAX_STEPS)


class Diverged(RuntimeError):
    """A loss or Q value became NaN or infinite; the last good checkpoint is kept."""


class interrupt_flag:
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


def rank(row: dict) -> tuple[int, float] | None:
    """How a scored row's policy ranks on the validation suite, larger better: the episodes it held, then its score
    (None where the row was not scored). A row written before ``eval_held`` existed ranks by its score."""
    score = row.get("eval_score")
    return None if score is None else (row.get("eval_held") or 0, score)


def patience_spent(rows: list[dict], patience: int, since_column: str = "success") -> bool:
    """Whether ``patience`` evaluations have passed since the first row with ``since_column`` (the first success, or
    the first controller) without a better rank (:func:`rank`)."""
    best = since = None
    for r in rows:
        score = rank(r)
        if score is not None:
            improved = best is None or score > best
            best = score if improved else best
            if since is not None:
                since = 0 if improved else since + 1
        if since is None and r.get(since_column):
            since = 0
    return since is not None and since >= patience


STATUS = {"controller": RunStatus.CONTROLLER, "first-success": RunStatus.SUCCESS, "paper": RunStatus.PAPER}
"""The status a run stopped by each stop rule ends with."""


def _stop_column(cfg: TrainConfig) -> str | None:
    """The progress column that ends a run under its stop rule."""
    if cfg.stop == "paper":
        return "paper_criterion_cumulative" if cfg.paper_average == "cumulative" else "paper_criterion"
    return {"first-success": "success", "controller": "controller"}.get(cfg.stop)


class StopRule:
    """The run's stop rule, read after each episode's row: the status it stops with, or None to go on."""

    def __init__(self, cfg: TrainConfig):
        self.cfg, self.column = cfg, _stop_column(cfg)

    def __call__(self, rows: list[dict]) -> str | None:
        if not rows:
            return None
        if self.cfg.patience:
            spent = patience_spent(rows, self.cfg.patience, self.column or "success")
            return STATUS[self.cfg.stop] if spent else None
        return STATUS[self.cfg.stop] if self.column and rows[-1].get(self.column) else None
