"""The swing-up task of the paper (section 4.1) and the MathWorks example: observation, reward,
termination, truncation and initial states, as pure ``jax.numpy`` functions shared by the
environment, the compiled training loop and the evaluation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from invpend._jax import jnp

INITIAL_STATES = ("hanging", "upright", "random-hanging", "random-upright")


@dataclass(frozen=True)
class TaskConfig:
    """The reward's weights and the episode's length.

    The reward is paper Eq. 20: ``r_t = -scale * (theta_weight*theta_t^2 + x_weight*x_t^2 +
    force_weight*u_{t-1}^2) - out_of_track_penalty * B_t``, theta wrapped to (-pi, pi].
    """

    max_steps: int = 1250
    """Steps of Ts = 20 ms before truncation: 25 s (MathWorks example)."""
    reward_scale: float = 0.1
    theta_weight: float = 5.0
    x_weight: float = 1.0
    force_weight: float = 0.05
    out_of_track_penalty: float = 100.0
    track_limit: float = 3.5
    """The episode terminates on the step where |x| > track_limit."""

    def __post_init__(self):
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ValueError(f"max_steps must be a whole number >= 1, got {self.max_steps!r}")
        for name in ("reward_scale", "theta_weight", "x_weight", "force_weight", "out_of_track_penalty", "track_limit"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


def wrap_angle(theta):
    """theta wrapped to (-pi, pi]; works on numpy and JAX arrays alike."""
    xp = jnp if not isinstance(theta, (float, int, np.ndarray, np.floating)) else np
    return math.pi - xp.mod(math.pi - theta, 2 * math.pi)


def observation(state):
    """[sin theta, cos theta, theta_dot, x, x_dot] (5 values, float32)."""
    x, x_dot, theta, theta_dot = state[..., 0], state[..., 1], state[..., 2], state[..., 3]
    return jnp.stack([jnp.sin(theta), jnp.cos(theta), theta_dot, x, x_dot], axis=-1).astype(jnp.float32)


def out_of_track(state, task: TaskConfig):
    return jnp.abs(state[..., 0]) > task.track_limit


def reward(next_state, applied_force, task: TaskConfig):
    """Eq. 20 for the state reached after applying ``applied_force`` over one step (u_{t-1} of Simulink)."""
    theta = wrap_angle(next_state[..., 2])
    x = next_state[..., 0]
    cost = task.theta_weight * theta**2 + task.x_weight * x**2 + task.force_weight * applied_force**2
    return -task.reward_scale * cost - task.out_of_track_penalty * out_of_track(next_state, task)


def transition(state, force, disturbance, c, task: TaskConfig, substeps: int = 10):
    """One environment step: the plant's step, then the observation, the Eq. 20 reward and termination
    (pure, for ``jax.jit``): returns (next state, observation, reward, terminated, applied force)."""
    from invpend.plant import step

    nxt, applied = step(state, force, disturbance, c, substeps)
    return nxt, observation(nxt), reward(nxt, applied, task), out_of_track(nxt, task), applied


def initial_state(kind: str, rng: np.random.Generator | None = None, noise: float = 0.05) -> np.ndarray:
    """A starting state (x, x_dot, theta, theta_dot) at rest.

    :param kind: 'hanging' (theta = pi), 'upright' (theta = 0), or 'random-hanging' / 'random-upright':
        each of the four state variables perturbed by U(-noise, noise) (*ours*)
    :param rng: the generator for the random kinds
    :param noise: half-width of the uniform perturbation
    """
    if kind not in INITIAL_STATES:
        raise ValueError(f"unknown initial state {kind!r}; choose from {', '.join(INITIAL_STATES)}")
    theta = math.pi if kind.endswith("hanging") else 0.0
    state = np.array([0.0, 0.0, theta, 0.0])
    if kind.startswith("random"):
        rng = rng if rng is not None else np.random.default_rng()
        state = state + rng.uniform(-noise, noise, size=4)
    return state
