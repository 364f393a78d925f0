"""Worker processes for training: one XLA thread each, since seeds run as processes, one per core, and
they end with the process that started them.

This module imports nothing heavy: the flag must be set before JAX is first imported.
"""

import ctypes
import os
import signal
import sys

SINGLE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def worker_flags(flags: str | None = None) -> str:
    """The user's ``XLA_FLAGS`` (default: this process's) with the one-thread flags added where the user has not set
    them: every worker, a local process or a Ray task, computes with the flags the user chose."""
    flags = os.environ.get("XLA_FLAGS", "") if flags is None else flags
    given = flags.split()
    names = {flag.split("=", 1)[0] for flag in given}
    return " ".join(given + [flag for flag in SINGLE_THREAD_XLA.split() if flag.split("=", 1)[0] not in names])


def single_threaded() -> None:
    """Ask XLA for one compute thread beside the user's own flags (JAX reads ``XLA_FLAGS`` on import)."""
    os.environ["XLA_FLAGS"] = worker_flags()


def worker_initializer() -> None:
    """For a pool's worker processes: when the parent dies (even by SIGKILL), the worker gets SIGTERM,
    which a training run treats like Ctrl-C (it saves at the end of the episode and stops), instead of
    training on as an orphan. Linux only; elsewhere a no-op."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except OSError:
            pass
