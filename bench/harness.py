"""What every benchmark shares, so that each script holds only its measurement: its command line (the description
from its docstring, seeds, agents, an output folder, ``--set NAME=VALUE``), and its tables in Markdown, as
``docs/benchmarks.md`` shows them. The statistics over seeds are the package's (:mod:`invpend.reproduction.stats`).

    import harness
    ap = harness.parser(__doc__)
    harness.add_seeds(ap, 10)
    args = ap.parse_args()
    print(harness.head("agent", "steps/s:", "ratio:"))   # a trailing ':' right-aligns the column
    print(harness.row(name, f"{rate:,.0f}", f"{ratio:.2f}"))
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path


def parser(doc: str | None) -> argparse.ArgumentParser:
    """A benchmark's parser, described by its docstring's first paragraph."""
    return argparse.ArgumentParser(description=(doc or "").split("\n\n")[0])


def add_seeds(ap: argparse.ArgumentParser, default: int) -> None:
    """``--seeds N`` (how many) and ``--first-seed K``: :func:`seeds` gives the list."""
    ap.add_argument("--seeds", type=int, default=default, help=f"seeds (default {default})")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")


def seeds(args: argparse.Namespace) -> list[int]:
    """The seeds :func:`add_seeds`' flags name."""
    return list(range(args.first_seed, args.first_seed + args.seeds))


def add_agents(ap: argparse.ArgumentParser, default: str) -> None:
    """``--agents A,B`` (registered agents' names, comma-separated): :func:`names` splits them."""
    ap.add_argument("--agents", default=default, help=f"comma-separated (default {default})")


def names(text: str) -> list[str]:
    """A comma-separated list's items."""
    return [part.strip() for part in text.split(",") if part.strip()]


def add_out(ap: argparse.ArgumentParser, default: str) -> None:
    """``--out DIR``, where the benchmark keeps its runs (and reuses them)."""
    ap.add_argument("--out", type=Path, default=Path(default), help=f"the runs' folder (default {default})")


def add_settings(ap: argparse.ArgumentParser, help: str) -> None:
    """``--set NAME=VALUE`` (repeatable): :func:`settings` reads them."""
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help=help)


def settings(pairs: list[str]) -> dict:
    """``NAME=VALUE`` pairs by name, each value a Python literal where it reads as one (``3``, ``True``, ``true``,
    ``(64, 64)``), else its text."""
    values = {}
    for pair in pairs:
        name, _, text = pair.partition("=")
        try:
            values[name.strip()] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            values[name.strip()] = {"true": True, "false": False}.get(text.strip().lower(), text)
    return values


def head(*columns: str) -> str:
    """A Markdown table's header and rule; a column named with a trailing ``:`` is right-aligned (numbers)."""
    titles = [c[:-1] if c.endswith(":") else c for c in columns]
    rules = ["---:" if c.endswith(":") else "---" for c in columns]
    return row(*titles) + "\n" + row(*rules)


def row(*cells) -> str:
    """A Markdown table's row."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def estimate(e, spec: str = ".1f") -> str:
    """An estimate over seeds with its interval (:class:`invpend.reproduction.stats.Estimate`, or anything with
    ``value``, ``low`` and ``high``), as the tables show it: ``12.0 [9.0–15.5]``; ``spec`` formats each number."""
    return f"{e.value:{spec}} [{e.low:{spec}}–{e.high:{spec}}]"


def bounds(e, spec: str = ".0%") -> str:
    """An interval alone, as the tables show a share's: ``[40%–90%]``."""
    return f"[{e.low:{spec}}–{e.high:{spec}}]"

