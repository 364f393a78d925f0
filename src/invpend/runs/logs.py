"""A run's progress as TensorBoard event files (``train --tensorboard``), beside its ``progress.csv``.

The writer is tensorboardX's (the ``logs`` extra), which needs neither TensorFlow nor torch. Each episode's row
(:data:`invpend.runs.progress.PROGRESS`) becomes scalars at the episode's number, and again under ``by_steps/`` at
the run's environment steps so far; ``tensorboard --logdir RUN`` shows them, and a folder of seeds shows each seed as
its own run.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from invpend.errors import UsageError

FOLDER = "tensorboard"
"""The event files' folder inside a run's folder."""

SCALARS = {
    "reward": "episode/reward",
    "length": "episode/length",
    "q0": "episode/q0",
    "avg_reward": "episode/average_reward",
    "critic_loss": "train/critic_loss",
    "actor_loss": "train/actor_loss",
    "q_mean": "train/q_minibatch_mean",
    "alpha": "train/entropy_temperature",
    "eval_score": "validation/score",
    "eval_held": "validation/held",
    "controller": "validation/controller",
    "true_q0": "q0/true_return",
    "q0_hanging": "q0/critic_at_hanging",
    "success": "episode/success",
}
"""Each progress column written, and its tag; ``time/episode_s`` and ``time/steps_per_s`` come beside them."""
BY_STEPS = "by_steps/"
"""The prefix of each tag written again against the run's environment steps so far (Stable-Baselines3's axis, its
``total_timesteps``), beside the episodes' axis: runs whose episodes differ in length compare on it."""


def check_available() -> None:
    """Fail before any work when the writer is not installed."""
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        raise UsageError("--tensorboard needs tensorboardX: pip install 'invpend[logs]'") from None


@contextmanager
def board_of(run: Path, rows: list[dict], wanted: bool) -> Iterator[TensorBoardLog | None]:
    """A run's :class:`TensorBoardLog` where ``wanted`` (None otherwise), closed whichever way the run ends."""
    board = TensorBoardLog(run, rows) if wanted else None
    try:
        yield board
    finally:
        if board is not None:
            board.close()


class TensorBoardLog:
    """Scalars of each episode's progress row into ``run/tensorboard``; :meth:`close` flushes them."""

    def __init__(self, run: Path, rows: list[dict]):
        check_available()
        from tensorboardX import SummaryWriter

        self.writer = SummaryWriter(logdir=str(Path(run) / FOLDER))
        self.last = rows[-1] if rows else None  # a resumed run logs from the row after its checkpoint

    def write(self, row: dict) -> None:
        step = row["episode"]
        for column, tag in SCALARS.items():
            value = row.get(column)
            if value is not None:
                self.writer.add_scalar(tag, float(value), step)
                self.writer.add_scalar(BY_STEPS + tag, float(value), row["steps"])
        before = self.last or {"wall_s": 0.0, "steps": 0}
        seconds = row["wall_s"] - before["wall_s"]
        self.writer.add_scalar("time/episode_s", seconds, step)
        if seconds > 0:
            self.writer.add_scalar("time/steps_per_s", (row["steps"] - before["steps"]) / seconds, step)
        self.last = row

    def close(self) -> None:
        self.writer.close()
