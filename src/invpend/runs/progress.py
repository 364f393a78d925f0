"""A run's ``progress.csv``: its columns (:data:`PROGRESS`), writing and reading it, and the averages of the paper's
criterion that each row holds."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from invpend.host.files import atomic_write
from invpend.training.config import TrainConfig

__all__ = ["PROGRESS", "append_progress", "paper_averages", "read_progress", "write_progress"]

PROGRESS = {
    "episode": int, "steps": int, "updates": int, "reward": float, "avg_reward": float, "q0": float,
    "paper_criterion": bool, "success": bool, "wall_s": float, "mean_reward": float,
    "paper_criterion_cumulative": bool, "true_q0": float, "q0_hanging": float, "eval_score": float,
    "eval_held": int, "length": int, "critic_loss": float, "actor_loss": float, "q_mean": float, "alpha": float,
    "controller": bool,
}
"""The columns of ``progress.csv`` and their types, in order: the episode number (from 1), environment steps
and gradient updates so far, the episode's reward, its average over the last ``paper_window`` episodes
(the MathWorks example's), Episode Q0 (the critic at the episode's start), whether the windowed paper
criterion holds, whether the deterministic success check passed, the wall time since the run began (its
set-up and every compilation included; a resumed run adds its own), the
mean reward over all episodes so far (the paper's own average), whether the paper's criterion holds on
that, and, every ``true_q0_every`` episodes (empty otherwise), the true discounted return of the
deterministic episode from hanging beside the critic's estimate there, and, where the policy was scored on
the validation suite (every ``eval_every`` episodes and after every successful episode), its score and how many of
the suite's episodes it held (:mod:`invpend.training.validation`); then the episode's length in steps, and the
means over its gradient updates of the critics' loss, the actor's loss and the minibatches' mean Q (empty in an
episode that learned nothing), and for SAC the entropy temperature alpha (empty for the other agents); last, where
the policy was scored, whether it is a controller: it held the suite's share ``controller_share``
(:func:`invpend.training.validation.is_controller`). The first row where it did counts the episodes to a
controller."""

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


def paper_averages(rows: list[dict], cfg: TrainConfig) -> dict:
    """The windowed and the cumulative average rewards and whether each meets the paper's threshold."""
    window = float(np.mean([r["reward"] for r in rows[-cfg.paper_window:]]))
    cumulative = float(np.mean([r["reward"] for r in rows]))
    return {"avg_reward": window, "paper_criterion": window >= cfg.paper_threshold, "mean_reward": cumulative,
            "paper_criterion_cumulative": cumulative >= cfg.paper_threshold}
