"""JAX for invpend's modules, imported when first used, and the scope in which the plant runs in float64.

The plant is integrated in float64 so that it agrees with an independent integrator to far better than
1e-6 over 10 s (``docs/task.md``); the agents' networks set float32 explicitly. A library must not change
its user's process, so the 64-bit mode is never switched on globally: the pure functions ask for the
default float type (``float``), which is float64 inside :func:`float64_scope` and float32 outside it, and
every entry point that runs the plant in JAX (training, the robustness maps, a rail design, identification,
export) runs inside that scope; the environment and ``simulate`` step it in numpy and numba, in float64. A user
who calls the pure functions in their own ``jax.jit`` gets their own precision; ``jax.enable_x64(True)`` around the
call gives float64.

``jax`` and ``jnp`` here are modules imported at their first attribute's use: the Gymnasium environment steps on
numba and never touches them, so making and stepping it imports no JAX (about a second and a half saved).
"""

import functools
import importlib
import types
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ParamSpec, TypeVar

import numpy as np

__all__ = ["QUICK_TO_COMPILE", "float64", "float64_scope", "jax", "jit", "jnp", "namespace"]

P = ParamSpec("P")
R = TypeVar("R")


class _OnFirstUse(types.ModuleType):
    """A module that is imported when one of its attributes is first read."""

    def __getattr__(self, name: str) -> Any:
        return getattr(importlib.import_module(self.__name__), name)


if TYPE_CHECKING:  # pragma: no cover - type checkers see the modules themselves
    import jax
    import jax.numpy as jnp
else:
    jax = _OnFirstUse("jax")
    jnp = _OnFirstUse("jax.numpy")


def namespace(*values: Any) -> Any:
    """The array namespace for ``values``: numpy where every one is a numpy value or a Python number (one rig in
    floats, stepped from Python without JAX), else ``jax.numpy`` (traced, batched or JAX arrays). The functions
    written over it (the plant's derivatives, the task's, the sensors', the controllers' laws) carry out the same
    IEEE operations in either."""
    numpy_like = (float, int, complex, np.ndarray, np.generic)
    for value in values:  # a value that names its own namespace: a law traced into C (invpend.export.traced)
        own = getattr(value, "__invpend_namespace__", None)
        if own is not None:
            return own()
    return np if all(isinstance(value, numpy_like) for value in values) else jnp


def float64_scope() -> Any:
    """A context in which JAX's default float is float64 (thread-local; the previous setting returns on exit)."""
    return jax.enable_x64(True)


def float64(function: Callable[P, R]) -> Callable[P, R]:
    """Decorate ``function`` to run in :func:`float64_scope`."""

    @functools.wraps(function)
    def in_float64(*args: P.args, **kwargs: P.kwargs) -> R:
        with jax.enable_x64(True):
            return function(*args, **kwargs)

    return in_float64


QUICK_TO_COMPILE = {"xla_cpu_use_fusion_emitters": False}
"""XLA options for a program compiled at each command and run a few hundred times (identify's fit): XLA's classic
CPU emitters, not its newer fusion emitters, which took 4.1-5.0 s to compile the fit's program of a 1 kHz log where
the classic ones took 1.8-2.6 s, each run as fast (one core of an AMD EPYC virtual machine, jaxlib 0.10.2). Not the
trainer's: its episodes ran 2.5 times slower by them (docs/benchmarks.md)."""


def jit(function: Callable[P, R], compiler_options: dict[str, Any] | None = None, **options: Any) -> Callable[P, R]:
    """``jax.jit(function, **options)``, made at the first call: a module that defines it imports no JAX.
    ``compiler_options`` are XLA's for this program alone (nothing global changes); where this jaxlib does not
    know one (XLA retires its options), the program is compiled without them."""
    compiled = None

    @functools.wraps(function)
    def call(*args: P.args, **kwargs: P.kwargs) -> R:
        nonlocal compiled
        if compiled is None and compiler_options:
            try:
                tuned = jax.jit(function, compiler_options=compiler_options, **options)
                out = tuned(*args, **kwargs)
            except (TypeError, jax.errors.JaxRuntimeError) as error:
                if "compile option" not in str(error) and "compiler_options" not in str(error):
                    raise
            else:
                compiled = tuned
                return out
        if compiled is None:
            compiled = jax.jit(function, **options)
        return compiled(*args, **kwargs)

    return call
