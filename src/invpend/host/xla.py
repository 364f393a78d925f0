"""Worker processes for training: one XLA thread each, since seeds run as processes, one per core, and
they end with the process that started them.

This module imports nothing heavy: the flag must be set before JAX is first imported.
"""

import contextlib
import ctypes
import os
import signal
import sys
from collections.abc import Iterator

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
    off. It must run before JAX is imported; the command line calls it. The library's :func:`invpend.train` keeps
    the same cache for the span of a run instead (:func:`compilation_cache_during_run`).

    XLA's compiled programs are stored under a key of the program, the compiler's options and the XLA flags, so a
    program read from the cache is the one a compilation would give, and its numbers are the same
    (``tests/runs/test_compilation_cache.py``)."""
    if "JAX_COMPILATION_CACHE_DIR" in os.environ:
        return
    folder = compilation_cache_folder()
    if folder is not None:
        os.environ["JAX_COMPILATION_CACHE_DIR"] = folder
        # every program, not only those that took a second to compile: a run's set-up compiles many small ones
        os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")


@contextlib.contextmanager
def compilation_cache_during_run(wanted: bool = True) -> Iterator[None]:
    """JAX's persistent compilation cache on for the span of a library call (:func:`invpend.train`), in
    :func:`compilation_cache_folder`, and JAX's configuration as it was afterwards: a guest's cache, not a change to
    its caller's process. Nothing is done if the caller has a cache of their own (``jax_compilation_cache_dir`` set,
    as the command line sets it), if :data:`CACHE_SWITCH` is ``off``, or unless ``wanted``."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache as cache

    folder = compilation_cache_folder() if wanted else None
    if folder is None or getattr(jax.config, "jax_compilation_cache_dir") is not None:  # noqa: B009 (untyped)
        yield
        return
    before = getattr(jax.config, "jax_persistent_cache_min_compile_time_secs")  # noqa: B009 (untyped)
    jax.config.update("jax_compilation_cache_dir", folder)
    # every program, not only those that took a second to compile: a run's set-up compiles many small ones
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    cache.reset_cache()  # JAX decides once whether a cache is used: it decides again, now and after the run
    try:
        yield
    finally:
        jax.config.update("jax_compilation_cache_dir", None)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", before)
        cache.reset_cache()
