"""Imports JAX with 64-bit floats enabled.

The plant is integrated in float64 so that it agrees with an independent integrator to far better
than 1e-6 over 10 s (docs/task.md); the agents' networks set float32 explicitly. Every invpend module
that uses JAX imports it from here, so the flag is set before any array is made.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

__all__ = ["jax", "jnp"]
