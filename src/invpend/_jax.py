"""JAX for invpend's modules, and the scope in which the plant runs in float64.

The plant is integrated in float64 so that it agrees with an independent integrator to far better than
1e-6 over 10 s (``docs/task.md``); the agents' networks set float32 explicitly. A library must not change
its user's process, so the 64-bit mode is never switched on globally: the pure functions ask for the
default float type (``float``), which is float64 inside :func:`float64_scope` and float32 outside it, and
every entry point that runs the plant (the environment, simulation, training, the robustness maps,
export) runs inside that scope. A user who calls the pure functions in their own ``jax.jit`` gets their
own precision; ``jax.enable_x64(True)`` around the call gives float64.
"""

import functools

import jax
import jax.numpy as jnp

__all__ = ["float64", "float64_scope", "jax", "jnp"]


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
