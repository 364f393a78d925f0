"""The swing-up task as a functional JAX environment in gymnax's interface (the optional extra
``functional``: ``pip install 'invpend[functional]'``): the rig (:mod:`invpend.rig.step`) plus the task's
reward, termination and, optionally, the guard of the track's ends.

Pure ``reset(key, params)`` and ``step(key, state, action, params)`` that ``jax.jit``, ``jax.vmap`` and
``jax.lax.scan`` take, as in PureJaxRL-style training loops that run the environment and the agent in one
compiled program. Every effect of a rig is in ``params.rig`` (:class:`~invpend.rig.step.RigParams`: the plant,
actuator and encoders' constants, the rail, the sensor noise and the delay), so a batch of rigs, fixed or drawn
from ranges as domain randomisation draws them, is one ``vmap``::

    import jax
    from invpend.envs.gymnax_env import CartPoleSwingUp
    from invpend.rig.params import PlantParams
    from invpend.rig.variation import draw, parse_range

    env = CartPoleSwingUp()
    ranges = tuple(parse_range(r) for r in ("pole_mass=0.5x:2x", "obs_noise=0:0.01", "action_delay=0:2"))
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    with jax.enable_x64(True):  # rigs are drawn in float64, as the trainer draws them
        params = jax.vmap(lambda k: env.default_params.replace(rig=draw(ranges, k, PlantParams())))(keys)
        obs, state = jax.vmap(env.reset)(keys, params)

With ``estimate=True`` the observation is made of the encoders' positions and velocities estimated from them
(:mod:`invpend.rig.sensing`), as a rig with encoders gives it. The env computes in the caller's precision:
float32 by default, float64 under ``jax.enable_x64(True)``.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

try:
    from gymnax.environments import environment, spaces
except ImportError as e:  # pragma: no cover - depends on the extra
    raise ImportError("invpend.envs.gymnax_env needs gymnax: pip install 'invpend[functional]'") from e

from invpend.envs.gym_env import check_episode
from invpend.envs.task import TaskConfig, initial_state, observation, out_of_track
from invpend.envs.transition import TaskWiring, start, transition
from invpend.errors import InvalidValue, truth, whole_number
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.variation import fixed

__all__ = ["CartPoleSwingUp", "EnvParams", "EnvState"]


@struct.dataclass
class EnvState(environment.EnvState):
    """The rig's state, its last reading and the step count."""

    rig: rig.RigState
    """The plant's true state, the actuator's force, the delay line and the encoders' last reading."""
    reading: jax.Array
    """What the sensors gave after the last step (the observation is made of it)."""
    time: int


@struct.dataclass
class EnvParams(environment.EnvParams):
    """What may differ between copies of the environment (each a pytree leaf, so that ``vmap`` batches it)."""

    rig: rig.RigParams = struct.field(default_factory=lambda: fixed({}, PlantParams()))
    """The rig (:func:`invpend.rig.variation.fixed` or :func:`~invpend.rig.variation.draw`; stack several with
    :func:`invpend.rig.step.stack`)."""
    max_steps_in_episode: int = TaskConfig().steps(PlantParams.control_period)
    """Truncation after this many control periods (by default the task's 25 s at 20 ms)."""


def _checked(params: Any) -> rig.RigParams:
    """``params.rig``, refused at trace time unless ``params`` is one copy's :class:`EnvParams`."""
    if not isinstance(params, EnvParams):
        raise InvalidValue(f"params must be the environment's EnvParams (env.default_params), got "
                           f"{type(params).__name__}")
    if not isinstance(params.rig, rig.RigParams):
        raise InvalidValue(f"EnvParams.rig must be a RigParams (invpend.rig.variation.fixed or draw), got "
                           f"{type(params.rig).__name__}")
    rig.check_one(params.rig, "EnvParams.rig")
    return params.rig


class CartPoleSwingUp(environment.Environment[EnvState, EnvParams]):
    """Swing the pole up from hanging and balance it: the task of :class:`invpend.envs.gym_env.CartPoleSwingUpEnv`
    (the same action and observation, the Eq. 20 reward, the same starting states and episode end),
    without disturbance forces. After an episode ends, ``step`` resets as gymnax does and gives the last
    observation in ``info["final_observation"]``.

    A NaN or infinite action commands no force (``info["action"]`` is 0), so that one bad output in a batch of
    copies does not poison the others; an action of another shape, or params that are not one copy's
    :class:`EnvParams`, are refused when the step is traced.

    :param task: the reward's weights (its duration at ``control_period`` is the default of
        ``max_steps_in_episode``)
    :param initial: 'hanging' (default), 'upright', 'random-hanging', 'random-upright' or 'anywhere'
    :param initial_noise: half-width of the random initial perturbation
    :param substeps: RK4 substeps per control period
    :param control_period: the control period in s (a fact of the rig, the same for every copy)
    :param estimate: observe the encoders' positions and velocities estimated from them, not the state
    :param track_guard: guard the track's ends (:mod:`invpend.envs.guard`): where the cart could no longer stop,
        full force toward the centre replaces the action; ``info["action"]`` is the action applied
    """

    def __init__(self, task: TaskConfig | None = None, initial: str = "hanging", initial_noise: float = 0.05,
                 substeps: int = PlantParams.substeps, estimate: bool = False, track_guard: bool = False,
                 control_period: float = PlantParams.control_period):
        super().__init__()
        initial_noise, _ = check_episode(initial, initial_noise, None, task)
        whole_number("substeps", substeps, 1)
        loop = PlantParams(substeps=substeps, control_period=control_period)  # both checked as a plant's
        self.task = task if task is not None else TaskConfig()
        self.initial, self.initial_noise = initial, initial_noise
        self.substeps, self.track_guard = substeps, truth("track_guard", track_guard)
        # noise and delay are always wired: a rig without them adds zero and hands on the command itself
        self.wiring = TaskWiring(rig.Wiring.of(loop, delayed=True, noisy=True, estimate=truth("estimate", estimate)),
                                 self.task, "rig" if self.track_guard else None)
        self.obs_shape = (5,)

    @property
    def default_params(self) -> EnvParams:
        return EnvParams(max_steps_in_episode=self.task.steps(self.wiring.rig.dt))

    def step_env(self, key: jax.Array, state: EnvState, action: Any, params: EnvParams
                 ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, dict[Any, Any]]:
        p = _checked(params)
        if jnp.size(action) != 1:  # shapes are known when the step is traced: this costs nothing at run time
            raise InvalidValue(f"the action must hold one value (shape (1,)), got shape {jnp.shape(action)}")
        action = jnp.reshape(action, (1,))
        # a NaN or infinite action commands no force: one bad output of a network must not poison the batch
        action = jnp.clip(jnp.where(jnp.isfinite(action), action, 0.0), -1.0, 1.0)
        after, obs, reward, terminated, info = transition(key, start(state.rig, 0), action, p, self.wiring)
        next_state = EnvState(rig=after.rig, reading=info["reading"], time=state.time + 1)
        return obs, next_state, reward, terminated, {"force": after.rig.applied, "action": info["action"]}

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        _checked(params)
        start = jnp.asarray(initial_state(self.initial, key, self.initial_noise), dtype=float)
        # fold_in: the start is drawn from the key itself, as before the rig had sensors
        state, reading = rig.reset(jax.random.fold_in(key, 1), start, params.rig, self.wiring.rig)
        return observation(reading), EnvState(rig=state, reading=reading, time=0)

    def get_obs(self, state: EnvState, params: EnvParams | None = None, key: jax.Array | None = None) -> jax.Array:
        return observation(state.reading)

    def is_terminated(self, state: EnvState, params: EnvParams) -> jax.Array:
        return out_of_track(state.rig.plant, params.rig.track_limit)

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
