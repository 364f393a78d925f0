"""What every command of the command line shares: argument types, the checks of an output before any work, the
rig file read, the tables' console, the exit codes."""

from __future__ import annotations

import argparse
import errno
import math
import os
import sys
from pathlib import Path

from invpend.errors import UsageError, shown

RIG_HELP = "a rig file (invpend identify writes one): its plant is the nominal one"
SEED_HELP = "the disturbance's seed (default 23341)"
INITIAL_HELP = "starting state (default: upright for the balance controllers pid, lqr and lqrd, hanging otherwise)"
SET_HELP = "a parameter of the simulated plant (repeatable); the controller keeps its model"
EXIT_USAGE = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
"""What a Unix tool killed by SIGPIPE gives: the reader (``| head``) closed the pipe before the output ended."""
MAX_SEEDS = 1000
"""The most seeds one command trains."""
WRITE_FAILURES = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT, errno.EFBIG}
"""The errors of a write that fails for the machine's reasons, answered in one line: the disk is full, the folder
read-only or not ours, the file too large."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse prints usage over several lines; we want one line
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {shown(text)}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {shown(text)}") from None


def _positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {shown(text)}")
    return value


def _count(text: str) -> int:
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {shown(text)}")
    return value


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {shown(text)}") from None
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0, got {shown(text)}")
    if len(seeds) > MAX_SEEDS:
        raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds at once, got {len(seeds)}")
    return seeds


def check_writable(path: str | None, what: str) -> None:
    """Fail before any work if ``path`` cannot be written."""
    if path is None:
        return
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise UsageError(f"cannot write {what} {path}: it is a directory")
    if not parent.is_dir():
        raise UsageError(f"cannot write {what} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UsageError(f"cannot write {what} {path}: permission denied")


FIGURE_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")
"""The file types a figure is drawn as (matplotlib's savefig, by the file's suffix)."""


def check_figure(path: str | None, what: str = "plot") -> None:
    """Fail before any work if ``path`` cannot be written or does not end in a figure's file type."""
    if path is None:
        return
    check_writable(path, what)
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise UsageError(f"cannot draw {what} {path}: its name must end in one of .{', .'.join(FIGURE_FORMATS)}")


def _make_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create {path}: {e.strerror}") from None
    return path


def _json_safe(value):
    """NaN has no JSON spelling: it becomes null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def console(stderr: bool = False):
    """Where the command prints its tables (:func:`invpend.host.console.console_on`: stdout, or stderr)."""
    from invpend.host.console import console_on

    return console_on(sys.stderr if stderr else sys.stdout)


def _print_metrics(title: str, m) -> None:
    from rich.table import Table

    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in m.as_dict().items():
        if isinstance(value, float):
            text = "—" if math.isnan(value) else f"{value:.4g}"
        elif isinstance(value, list):
            text = ", ".join("—" if math.isnan(v) else f"{v:.3g}" for v in value) or "—"
        else:
            text = str(value)
        table.add_row(key, text)
    console().print(table)


def _rig_file(args):
    """``--rig``'s rig file, refused where ``--controller`` is designed on what its log did not identify."""
    from invpend.controllers.registry import check_design
    from invpend.rig.rigfile import load_rig

    rig = load_rig(args.rig)
    controller = getattr(args, "controller", None)
    for name in controller if isinstance(controller, list) else [controller]:
        if isinstance(name, str):
            check_design(name, rig, args.rig)
    return rig


def _note_unidentified(path: str, consequence: str) -> None:
    """A note on stderr naming what the rig file's log did not identify of a design's needs, and what follows."""
    from invpend.rig.rigfile import load_rig

    rig = load_rig(path)
    missing = rig.unidentified(("cart_mass", "pole_mass", "pole_half_length"))
    if missing:
        print(f"note: rig file {path}: its log did not identify {', '.join(missing)}; {consequence}", file=sys.stderr)


def _rig_plant(args):
    """The nominal plant: ``--rig``'s, else the paper's."""
    from invpend.rig.params import PlantParams

    return _rig_file(args).plant if getattr(args, "rig", None) else PlantParams()


def _simulated_plant(args):
    """The plant ``simulate`` and ``animate`` run: the rig file's (or the paper's) with ``--set``."""
    return _rig_plant(args).with_assignments(args.set or [])
