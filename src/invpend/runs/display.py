"""What a training run shows while it trains, as Stable-Baselines3's ``learn(progress_bar=True)`` and ``verbose``
do: a progress bar of its episodes (rich), or a line per evaluation and at the end, on stderr."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from invpend.errors import is_whole, shown
from invpend.training.config import TrainConfig

__all__ = ["VERBOSITY", "check_display", "shown_while_training"]

VERBOSITY = (0, 1)
"""0: nothing printed; 1: the run's start, each evaluation of the validation suite and its end, one line each."""

Callback = Callable[[dict], "bool | None"]


def check_display(progress_bar: object, verbose: object) -> None:
    """``TypeError``/``ValueError`` naming the argument unless ``progress_bar`` is a bool and ``verbose`` 0 or 1."""
    if not isinstance(progress_bar, bool):
        raise TypeError(f"progress_bar must be True or False, got {shown(progress_bar)}")
    if not is_whole(verbose, 0, max(VERBOSITY)):
        raise ValueError(f"verbose must be 0 (silent) or 1 (a line per evaluation), got {shown(verbose)}")


def _rewards(row: dict) -> str:
    return f"reward {row['reward']:9.1f}  avg {row['avg_reward']:9.1f}  success {'yes' if row['success'] else 'no'}"


@contextmanager
def shown_while_training(cfg: TrainConfig, progress_bar: bool = False, verbose: int = 0,
                         callback: Callback | None = None, stream=None) -> Iterator[Callback | None]:
    """The callback a run calls with each episode's row: ``callback`` (the user's, its return value kept) after
    the bar's or the line's update. ``stream``: where they go (stderr by default; the command line's bar goes to
    stdout unless it prints JSON there)."""
    if not progress_bar and not verbose:
        yield callback
        return
    from invpend.training import validation

    stream = stream or sys.stderr
    episodes = len(validation.track_limits(cfg))
    say = (lambda line: print(line, file=stream, flush=True)) if verbose else (lambda line: None)
    say(f"training {cfg.agent} ({cfg.max_episodes} episodes at most, seed {cfg.seed})")
    latest = {"validation": ""}  # the bar keeps showing the last evaluation until the next one

    def report(row: dict) -> None:
        if row.get("eval_score") is not None:
            latest["validation"] = (f"  validation {row['eval_held']}/{episodes} held, "
                                    f"score {row['eval_score']:.3f}")
            if not progress_bar:
                say(f"episode {row['episode']}: {_rewards(row)}{latest['validation']}")

    def chained(update: Callable[[dict], None]) -> Callback:
        def on_episode(row: dict) -> bool | None:
            report(row)
            update(row)
            return callback(row) if callback is not None else None

        return on_episode

    if not progress_bar:
        yield chained(lambda row: None)
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from invpend.host.console import console_on

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[info]}"), transient=False, console=console_on(stream)) as bar:
        task = bar.add_task(f"{cfg.agent} seed {cfg.seed}", total=cfg.max_episodes, info="")
        yield chained(lambda row: bar.update(task, completed=row["episode"],
                                             info=_rewards(row) + latest["validation"]))
