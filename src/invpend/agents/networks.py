"""The paper's actor and critic (Table 2 and the MathWorks example), in flax.

- Critic: observation -> FC128 -> ReLU -> FC200; action -> FC200; the two added -> ReLU -> FC1.
- Actor: observation -> FC128 -> ReLU -> FC200 -> ReLU -> FC1 -> tanh (x force_limit outside).

Networks work in float32 whatever JAX's default float is. The critic takes the normalised action in
[-1, 1] (*ours*; the example feeds newtons).
"""

from __future__ import annotations

import flax.linen as nn

from invpend._jax import jnp


class Actor(nn.Module):
    hidden: tuple[int, int] = (128, 200)

    @nn.compact
    def __call__(self, obs):
        h = obs.astype(jnp.float32)
        h = nn.relu(nn.Dense(self.hidden[0], param_dtype=jnp.float32, dtype=jnp.float32)(h))
        h = nn.relu(nn.Dense(self.hidden[1], param_dtype=jnp.float32, dtype=jnp.float32)(h))
        return jnp.tanh(nn.Dense(1, param_dtype=jnp.float32, dtype=jnp.float32)(h))


class Critic(nn.Module):
    hidden: tuple[int, int] = (128, 200)

    @nn.compact
    def __call__(self, obs, action):
        dense = lambda n: nn.Dense(n, param_dtype=jnp.float32, dtype=jnp.float32)  # noqa: E731
        h = nn.relu(dense(self.hidden[0])(obs.astype(jnp.float32)))
        h = dense(self.hidden[1])(h) + dense(self.hidden[1])(action.astype(jnp.float32))
        return dense(1)(nn.relu(h))[..., 0]
