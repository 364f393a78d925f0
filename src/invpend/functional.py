"""The swing-up task as a functional JAX environment in gymnax's interface (the optional extra
``functional``: ``pip install 'invpend[functional]'``).

Pure ``reset(key, params)`` and ``step(key, state, action, params)`` that ``jax.jit``, ``jax.vmap`` and
``jax.lax.scan`` take, as in PureJaxRL-style training loops that run the environment and the agent in one
compiled program. The plant's constants are in ``params``, so a batch of plants is one ``vmap``::

    import jax
    from invpend.functional import CartPoleSwingUp
    from invpend.plant import stacked_constants
    from invpend.params import PlantParams

    env = CartPoleSwingUp()
    params = env.default_params.replace(plant=stacked_constants([PlantParams(pole_mass=m) for m in (0.1, 0.2)]))
    obs, state = jax.vmap(env.reset, in_axes=(0, 0))(jax.random.split(jax.random.PRNGKey(0), 2), params)

The step is :func:`invpend.task.transition`, the one the Gymnasium environment and the trainer use. It
computes in the caller's precision: float32 by default, float64 under ``jax.enable_x64(True)``.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

try:
    from gymnax.environments import environment, spaces
except ImportError as e:  # pragma: no cover - depends on the extra
    raise ImportError("invpend.functional needs gymnax: pip install 'invpend[functional]'") from e

from invpend.actuator import actuate
from invpend.errors import InvalidValue
from invpend.params import PlantParams
from invpend.plant import PlantConstants, constants
from invpend.task import INITIAL_STATES, TaskConfig, initial_state, observation, out_of_track, transition

__all__ = ["CartPoleSwingUp", "EnvParams", "EnvState"]


@struct.dataclass
class EnvState(environment.EnvState):
    """The plant's state, the actuator's force and the step count."""

    physics: jax.Array
    """(x, x_dot, theta, theta_dot)."""
    motor: jax.Array
    """The actuator's force in N (:func:`invpend.actuator.actuate`), 0 at rest."""
    time: int


@struct.dataclass
class EnvParams(environment.EnvParams):
    """What may differ between copies of the environment (each a pytree leaf, so that ``vmap`` batches it)."""

    plant: PlantConstants = struct.field(default_factory=lambda: constants(PlantParams()))
    """The plant's constants (:func:`invpend.plant.constants`; stack several with ``stacked_constants``)."""
    track_limit: float = PlantParams.track_limit
    """The episode ends when |x| exceeds this (m)."""
    max_steps_in_episode: int = TaskConfig.max_steps
    """Truncation after this many steps of 20 ms."""


class CartPoleSwingUp(environment.Environment[EnvState, EnvParams]):
    """Swing the pole up from hanging and balance it: the task of :class:`invpend.env.CartPoleSwingUpEnv`
    (the same action and observation, the Eq. 20 reward, the same starting states and episode end),
    without disturbance forces. After an episode ends, ``step`` resets as gymnax does and gives the last
    observation in ``info["final_observation"]``.

    :param task: the reward's weights (its ``max_steps`` is the default of ``max_steps_in_episode``)
    :param initial: 'hanging' (default), 'upright', 'random-hanging', 'random-upright' or 'anywhere'
    :param initial_noise: half-width of the random initial perturbation
    :param substeps: RK4 substeps per 20 ms step
    """

    def __init__(self, task: TaskConfig | None = None, initial: str = "hanging", initial_noise: float = 0.05,
                 substeps: int = PlantParams.substeps):
        super().__init__()
        if initial not in INITIAL_STATES:
            raise InvalidValue(f"unknown initial state {initial!r}; choose from {', '.join(INITIAL_STATES)}")
        self.task = task if task is not None else TaskConfig()
        self.initial, self.initial_noise, self.substeps = initial, float(initial_noise), int(substeps)
        self.obs_shape = (5,)

    @property
    def default_params(self) -> EnvParams:
        return EnvParams(max_steps_in_episode=self.task.max_steps)

    def step_env(self, key: jax.Array, state: EnvState, action, params: EnvParams
                 ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, dict[Any, Any]]:
        command = jnp.clip(jnp.reshape(action, ()), -1.0, 1.0) * params.plant.force_limit
        motor, force = actuate(state.motor, command, params.plant)
        nxt, obs, reward, terminated, applied = transition(state.physics, force, 0.0, params.plant, self.task,
                                                           params.track_limit, self.substeps)
        return obs, EnvState(physics=nxt, motor=motor, time=state.time + 1), reward, terminated, {"force": applied}

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        physics = jnp.asarray(initial_state(self.initial, key, self.initial_noise), dtype=float)
        return observation(physics), EnvState(physics=physics, motor=jnp.zeros((), physics.dtype), time=0)

    def get_obs(self, state: EnvState, params=None, key=None) -> jax.Array:
        return observation(state.physics)

    def is_terminated(self, state: EnvState, params: EnvParams) -> jax.Array:
        return out_of_track(state.physics, params.track_limit)

    @property
    def name(self) -> str:
        return "invpend/CartPoleSwingUp-v0"

    @property
    def num_actions(self) -> int:
        return 1

    def action_space(self, params: EnvParams | None = None) -> spaces.Box:
        """The force as a fraction of the force limit, in [-1, 1]."""
        return spaces.Box(-1.0, 1.0, (1,), jnp.float32)

    def observation_space(self, params: EnvParams) -> spaces.Box:
        """[sin theta, cos theta, theta_dot, x, x_dot]."""
        big = jnp.finfo(jnp.float32).max
        high = jnp.array([1.0, 1.0, big, big, big], jnp.float32)
        return spaces.Box(-high, high, (5,), jnp.float32)
