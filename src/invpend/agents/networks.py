"""The paper's actor and critic (Table 2 and the MathWorks example), in flax.

- Critic: observation -> FC128 -> ReLU -> FC200; action -> FC200; the two added -> ReLU -> FC1.
- Actor: observation -> FC128 -> ReLU -> FC200 -> ReLU -> FC1 -> tanh (x force_limit outside).

Networks work in float32 whatever JAX's default float is. Three details follow MATLAB's toolbox in
the faithful configuration, each switchable (:class:`~invpend.agents.config.AgentConfig`): the weights
start Glorot-uniform with zero biases (the toolbox's default initialisers; flax's default is LeCun
normal); the critic's action path has no bias (the example sets its bias learn rate to 0, and it starts
at 0); and the critic sees the action in newtons (the example's actor ends in its scaling layer, so
the critic's action input is the force).
"""

from __future__ import annotations

import flax.linen as nn

from invpend._jax import jnp

INITIALISERS = {
    "glorot": nn.initializers.glorot_uniform(),
    "lecun": nn.initializers.lecun_normal(),
    "torch": nn.initializers.variance_scaling(1 / 3, "fan_in", "uniform"),
}
"""Kernel initialisers by name: MATLAB's default ('glorot', uniform), flax's ('lecun', normal) and
PyTorch's ('torch': U(-1/sqrt(fan_in), 1/sqrt(fan_in)), as Stable-Baselines3's layers start; biases
start at zero in every case, where PyTorch draws them from the same range)."""


POLICY_LAYERS = ("Dense_0", "Dense_1", "Dense_2")
"""The names of an actor's layers: its two hidden ReLU layers and its output. Given explicitly, so that SAC's
deterministic policy, the policy file and the export find them by name; they are the names flax would give them,
which the policy files and checkpoints of earlier runs hold (and from which flax derives each layer's initial
weights)."""
POLICY_OUTPUT = POLICY_LAYERS[-1]


def _dense(n: int, init: str, use_bias: bool = True, name: str | None = None) -> nn.Dense:
    return nn.Dense(n, use_bias=use_bias, kernel_init=INITIALISERS[init], param_dtype=jnp.float32,
                    dtype=jnp.float32, name=name)


def _trunk(hidden: tuple[int, int], init: str, obs):
    """The actors' two hidden ReLU layers (called inside a compact module)."""
    h = obs.astype(jnp.float32)
    h = nn.relu(_dense(hidden[0], init, name=POLICY_LAYERS[0])(h))
    return nn.relu(_dense(hidden[1], init, name=POLICY_LAYERS[1])(h))


class Actor(nn.Module):
    hidden: tuple[int, int] = (128, 200)
    initialiser: str = "glorot"

    @nn.compact
    def __call__(self, obs):
        h = _trunk(self.hidden, self.initialiser, obs)
        return jnp.tanh(_dense(1, self.initialiser, name=POLICY_OUTPUT)(h))


class Critic(nn.Module):
    hidden: tuple[int, int] = (128, 200)
    initialiser: str = "glorot"
    action_scale: float = 1.0
    """The critic sees the normalised action times this (the force limit: the action in newtons)."""
    action_bias: bool = False
    """Whether the action path's dense layer has a bias."""
    action_at_input: bool = False
    """Concatenate the action to the observation at the input (a plain MLP, as Stable-Baselines3's critic)
    instead of the paper's separate action path into the second layer."""
    layer_norm: bool = False
    """Layer normalisation before each hidden ReLU (as DroQ's and RLPD's critics), which keeps the critic stable
    under many updates per environment step."""

    def _norm(self, h):
        return nn.LayerNorm(dtype=jnp.float32, param_dtype=jnp.float32)(h) if self.layer_norm else h

    @nn.compact
    def __call__(self, obs, action):
        a = action.astype(jnp.float32) * jnp.float32(self.action_scale)
        if self.action_at_input:
            h = jnp.concatenate([obs.astype(jnp.float32), a], axis=-1)
            h = nn.relu(self._norm(_dense(self.hidden[0], self.initialiser)(h)))
            h = nn.relu(self._norm(_dense(self.hidden[1], self.initialiser)(h)))
            return _dense(1, self.initialiser)(h)[..., 0]
        h = nn.relu(self._norm(_dense(self.hidden[0], self.initialiser)(obs.astype(jnp.float32))))
        h = _dense(self.hidden[1], self.initialiser)(h) + _dense(self.hidden[1], self.initialiser, self.action_bias)(a)
        return _dense(1, self.initialiser)(nn.relu(self._norm(h)))[..., 0]


class GaussianActor(nn.Module):
    """SAC's actor: the :class:`Actor`'s layers with two outputs, the mean and the log standard deviation of a
    Gaussian before the tanh. Its first output's column of the last layer is the deterministic policy's."""

    hidden: tuple[int, int] = (128, 200)
    initialiser: str = "glorot"

    @nn.compact
    def __call__(self, obs):
        h = _trunk(self.hidden, self.initialiser, obs)
        out = _dense(2, self.initialiser, name=POLICY_OUTPUT)(h)
        return out[..., :1], out[..., 1:]
