"""invpend._jax: a program compiled with XLA options of its own, and without them where XLA does not know them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend._jax import QUICK_TO_COMPILE, jit


def _program(x, scale):
    return jnp.tanh(x * scale).sum() + jnp.cumsum(jnp.sin(x))[-1]


def test_a_program_compiled_with_its_options_computes_what_jax_jit_does():
    x = jnp.linspace(-2.0, 2.0, 101)
    ours = jit(_program, compiler_options=QUICK_TO_COMPILE, static_argnames=("scale",))
    np.testing.assert_allclose(ours(x, scale=1.5), jax.jit(_program, static_argnames=("scale",))(x, scale=1.5),
                               rtol=1e-6)
    assert float(ours(x, scale=0.5)) != float(ours(x, scale=1.5))  # a static argument still recompiles


def test_an_option_this_xla_does_not_know_compiles_without_it():
    x = jnp.arange(5.0)
    ours = jit(lambda v: v * 2.0, compiler_options={"xla_an_option_no_xla_has": True})
    np.testing.assert_array_equal(ours(x), x * 2.0)
    np.testing.assert_array_equal(ours(x + 1), (x + 1) * 2.0)


def test_an_error_of_the_program_itself_is_not_taken_for_an_unknown_option():
    ours = jit(lambda v: v.no_such_attribute, compiler_options=QUICK_TO_COMPILE)
    with pytest.raises(AttributeError):
        ours(jnp.ones(2))
