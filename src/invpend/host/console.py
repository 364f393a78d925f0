"""Where invpend prints its tables and bars: a rich console on a stream."""

from __future__ import annotations

from typing import Any, TextIO

__all__ = ["console_on"]


def console_on(stream: TextIO) -> Any:
    """A rich ``Console`` writing to ``stream``: a terminal's width, or, written to a pipe or a file, as wide as each
    table needs (rich would cut it to 80 columns)."""
    from rich.console import Console

    return Console(file=stream, width=None if stream.isatty() else 100_000)
