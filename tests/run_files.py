"""What the tests of runs share: a run's progress read back for comparison, and a stop in the middle of a run."""

import csv
import os
import signal


def progress_without_wall(path):
    """The rows of a ``progress.csv`` without the wall time, the one column that differs between equal runs."""
    with open(path) as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def interrupt_after(episode: int):
    """A ``callback`` that sends this process Ctrl-C once ``episode`` has been recorded."""

    def on_episode(row):
        if row["episode"] == episode:
            os.kill(os.getpid(), signal.SIGINT)

    return on_episode
