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


CACHE_SWITCH = "INVPEND_COMPILATION_CACHE"
"""The environment variable that places the command line's compilation cache: unset, the user's cache folder;
``off``, no cache; else the folder to use. A ``JAX_COMPILATION_CACHE_DIR`` of the user's own wins over both."""


def compilation_cache_folder() -> str | None:
    """Where the command line keeps JAX's persistent compilation cache (:data:`CACHE_SWITCH`), or None for none."""
    chosen = os.environ.get(CACHE_SWITCH, "").strip()
    if chosen.lower() in ("off", "0", "no", "false"):
        return None
    if chosen:
        return chosen
    import platform
    from importlib.metadata import PackageNotFoundError, version

    import platformdirs

    try:
        jaxlib = version("jaxlib")
    except PackageNotFoundError:  # pragma: no cover - jax needs jaxlib
        jaxlib = "unknown"
    # a compiled program is bound to the CPU it was compiled for and to the jaxlib that wrote it: a home folder
    # shared by the machines of a cluster keeps one cache for each
    return os.path.join(platformdirs.user_cache_dir("invpend"), "jax", f"{platform.node()}-jaxlib-{jaxlib}")


def use_compilation_cache() -> None:
    """Turn JAX's persistent compilation cache on for this process and the workers it starts, in
    :func:`compilation_cache_folder`, unless the user has placed it (``JAX_COMPILATION_CACHE_DIR``) or turned it
    off. It must run before JAX is imported; the command line calls it, and a library caller who wants the cache
    sets ``JAX_COMPILATION_CACHE_DIR`` or ``jax.config.update("jax_compilation_cache_dir", ...)`` themselves.

    XLA's compiled programs are stored under a key of the program, the compiler's options and the XLA flags, so a
    program read from the cache is the one a compilation would give, and its numbers are the same
    (``tests/test_compilation_cache.py``)."""
    if "JAX_COMPILATION_CACHE_DIR" in os.environ:
        return
    folder = compilation_cache_folder()
    if folder is not None:
        os.environ["JAX_COMPILATION_CACHE_DIR"] = folder
        # every program, not only those that took a second to compile: a run's set-up compiles many small ones
        os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
