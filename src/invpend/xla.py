"""XLA's threading for training: one thread per process, since seeds run as processes, one per core.

This module imports nothing heavy: the flag must be set before JAX is first imported.
"""

import os

SINGLE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def single_threaded() -> None:
    """Ask XLA for one compute thread, unless ``XLA_FLAGS`` is already set (JAX reads it on import)."""
    os.environ.setdefault("XLA_FLAGS", SINGLE_THREAD_XLA)
