"""The ``invpend`` command. It parses and checks the command line, calls one library function, and prints.

Errors a user can cause (:class:`~invpend.errors.InvpendError`) become one line on stderr with exit
code 2; anything else is a bug and keeps its traceback.

The library is imported inside each command, not at the top: importing JAX, flax and matplotlib
takes about 1.5 s here, which a bad flag or ``--help`` should not pay (measured: ``invpend frobnicate``
answers in 0.2 s this way).
"""

from __future__ import annotations

import argparse
import os
import sys

from invpend.cli.common import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, EXIT_USAGE, WRITE_FAILURES, _Parser
from invpend.cli.identify import _add_excite, _add_identify
from invpend.cli.rig import _add_emulate, _add_export, _add_run
from invpend.cli.simulate import _add_animate, _add_robustness, _add_simulate
from invpend.cli.train import _add_reproduce, _add_sweep, _add_train
from invpend.errors import InvpendError
from invpend.host.interrupts import heard_interrupts

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from invpend import __version__

    parser = _Parser(prog="invpend", description="Inverted-pendulum control with RL and classical controllers.")
    parser.add_argument("--version", action="version", version=f"invpend {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True
    for add in (_add_simulate, _add_train, _add_sweep, _add_reproduce, _add_robustness, _add_export, _add_animate,
                _add_excite, _add_identify, _add_run, _add_emulate):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:  # from the first line: a Ctrl-C while the handler goes in is heard too
        with heard_interrupts():
            return _main(argv)
    except KeyboardInterrupt:
        print("invpend: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        from invpend.host.xla import use_compilation_cache

        use_compilation_cache()
        return args.func(args)
    except InvpendError as e:
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:
        if e.errno not in WRITE_FAILURES:
            raise
        # a write that the checks before the work could not foresee (a full disk, a folder made read-only since)
        where = f" {e.filename}" if e.filename else ""
        print(f"invpend: error: cannot write{where}: {e.strerror}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("invpend: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # Python flushes stdout again at exit; pointing it at /dev/null keeps that from raising a second time
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
