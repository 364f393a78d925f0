"""JAX for invpend's modules, imported when first used, and the scope in which the plant runs in float64.

The plant is integrated in float64 so that it agrees with an independent integrator to far better than
1e-6 over 10 s (``docs/task.md``); the agents' networks set float32 explicitly. A library must not change
its user's process, so the 64-bit mode is never switched on globally: the pure functions ask for the
default float type (``float``), which is float64 inside :func:`float64_scope` and float32 outside it, and
every entry point that runs the plant (the environment, simulation, training, the robustness maps,
export) runs inside that scope. A user who calls the pure functions in their own ``jax.jit`` gets their
own precision; ``jax.enable_x64(True)`` around the call gives float64.

``jax`` and ``jnp`` here are modules imported at their first attribute's use: the Gymnasium environment steps on
numba and never touches them, so making and stepping it imports no JAX (about a second and a half saved).
"""

import functools
import importlib
import types
from typing import TYPE_CHECKING

__all__ = ["float64", "float64_scope", "jax", "jit", "jnp"]


class _OnFirstUse(types.ModuleType):
    """A module that is imported when one of its attributes is first read."""

    def __getattr__(self, name: str):
        return getattr(importlib.import_module(self.__name__), name)


if TYPE_CHECKING:  # pragma: no cover - type checkers see the modules themselves
    import jax
    import jax.numpy as jnp
else:
    jax = _OnFirstUse("jax")
    jnp = _OnFirstUse("jax.numpy")


def float64_scope():
    """A context in which JAX's default float is float64 (thread-local; the previous setting returns on exit)."""
    return jax.enable_x64(True)


def float64(function):
    """Decorate ``function`` to run in :func:`float64_scope`."""

    @functools.wraps(function)
    def in_float64(*args, **kwargs):
        with jax.enable_x64(True):
            return function(*args, **kwargs)

    return in_float64


def jit(function, **options):
    """``jax.jit(function, **options)``, made at the first call: a module that defines it imports no JAX."""
    compiled = None

    @functools.wraps(function)
    def call(*args, **kwargs):
        nonlocal compiled
        if compiled is None:
            compiled = jax.jit(function, **options)
        return compiled(*args, **kwargs)

    return call
