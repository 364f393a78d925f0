"""A native vector environment: N copies of the swing-up task stepped by one compiled, vmapped call.

``gym.make_vec(invpend.ENV_ID, num_envs=N, vectorization_mode="vector_entry_point")`` makes one. Each copy's step
is the task's one transition (:func:`invpend.envs.transition.transition`), batched with ``jax.vmap`` over the
states and, if ``params`` is a list, over the plants too. With encoders on any plant, every copy observes their
positions and the velocities estimated from them, as the single environment does.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from invpend._jax import float64, jax, jnp
from invpend.envs.gym_env import CartPoleSwingUpEnv, check_episode
from invpend.envs.task import TaskConfig, initial_state, observation
from invpend.envs.transition import TaskWiring, start, transition
from invpend.errors import InvalidValue, shown, whole_number
from invpend.rig import scalar
from invpend.rig import step as rig
from invpend.rig.disturbances import Disturbance, NoDisturbance
from invpend.rig.params import PlantParams
from invpend.rig.variation import fixed


def _batched_step(wiring: TaskWiring, plants: list[PlantParams]) -> Callable[..., Any]:
    """:func:`invpend.envs.transition.transition` over a batch of rigs, ``(states, motors, positions, actions,
    disturbances) -> (N, 15)``: the next state, observation, reward, terminated, applied force, the actuator's next
    force and the encoders' reading packed into one float64 array (one transfer back per step instead of seven). The
    plants are fixed for the environment's life, so they are compiled in rather than passed at every step (each
    argument costs dispatch time)."""
    params = rig.stack([fixed({}, p) for p in plants])

    def one(state: Any, motor: Any, positions: Any, action: Any, disturbance: Any, params: Any) -> Any:
        before = start(rig.RigState(state, motor, jnp.zeros(rig.MAX_DELAY + 1, state.dtype), positions, motor), 0)
        after, obs, reward, terminated, _ = transition(None, before, action, params, wiring, disturbance)
        scalars = jnp.stack([reward, terminated, after.rig.applied, after.rig.motor]).astype(state.dtype)
        return jnp.concatenate([after.rig.plant, obs.astype(state.dtype), scalars, after.rig.positions])

    batched = jax.vmap(one)
    return jax.jit(lambda states, motors, positions, actions, disturbances: batched(
        states, motors, positions, actions, disturbances, params))


class CartPoleSwingUpVectorEnv(VectorEnv):
    """``num_envs`` swing-up environments (:class:`~invpend.envs.gym_env.CartPoleSwingUpEnv`: the same spaces, reward,
    starting states and episode end per copy) stepped together.

    Autoreset follows Gymnasium's default (``AutoresetMode.NEXT_STEP``): the step after a copy's episode
    ends resets that copy, ignores its action and returns its first observation with reward 0. With
    ``autoreset_mode=AutoresetMode.SAME_STEP`` the step that ends an episode resets the copy at once and returns
    its new first observation; the last one is in ``info["final_obs"]`` (masked by ``info["_final_obs"]``), as
    Stable-Baselines3 and other same-step libraries expect (:class:`invpend.envs.sb3_vec_env.SB3VecEnv`).
    ``info`` holds ``state`` (num_envs, 4), ``force`` and ``disturbance`` (num_envs,).

    :param num_envs: how many copies
    :param params: one plant for all copies, or a sequence of ``num_envs`` plants (one per copy, the same
        ``substeps`` and control period), batched with ``vmap``
    :param disturbance: force on each cart, drawn per copy and episode from the environment's generator
    :param initial: starting state, as for the single environment
    :param initial_noise: half-width of the random initial perturbation
    :param task: reward weights and episode length
    :param max_episode_steps: steps before truncation (defaults to the task's duration at the plants' period)
    :param autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``AutoresetMode.SAME_STEP``
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, params: PlantParams | Sequence[PlantParams] | None = None,
                 disturbance: Disturbance | None = None, initial: str = "hanging", initial_noise: float = 0.05,
                 task: TaskConfig | None = None, max_episode_steps: int | None = None, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP):
        whole_number("num_envs", num_envs, 1)
        modes = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
        if autoreset_mode not in modes and autoreset_mode not in [m.value for m in modes]:
            raise InvalidValue(f"autoreset_mode must be {' or '.join(m.value for m in modes)}, "
                               f"got {shown(autoreset_mode)}")
        self.metadata = {**self.metadata, "autoreset_mode": AutoresetMode(autoreset_mode)}
        if disturbance is not None and not isinstance(disturbance, Disturbance):
            raise InvalidValue(f"disturbance must be a Disturbance of invpend.rig.disturbances, "
                               f"got {shown(disturbance)}")
        if render_mode is not None:
            raise InvalidValue("the vector environment does not render; use the single one")
        plants = [params or PlantParams()] * num_envs if not isinstance(params, Sequence) else list(params)
        if not all(isinstance(p, PlantParams) for p in plants):
            raise InvalidValue("params must be a PlantParams or a sequence of them, one per environment")
        if len(plants) != num_envs:
            raise InvalidValue(f"params holds {len(plants)} plants for {num_envs} environments")
        if len({(p.substeps, p.control_period) for p in plants}) != 1:
            raise InvalidValue("every plant of a vector environment needs the same substeps and control period")
        initial_noise, steps = check_episode(initial, initial_noise, max_episode_steps, task, plants[0].control_period)
        self.num_envs = num_envs
        self.params = plants
        self.task = task if task is not None else TaskConfig()
        self.disturbance = disturbance if disturbance is not None else NoDisturbance()
        self.initial, self.initial_noise, self.max_episode_steps = initial, initial_noise, steps
        self.render_mode = None
        self.dt = plants[0].control_period
        self._wiring = rig.Wiring.of(plants[0], estimate=any(p.has_encoders for p in plants))
        self._step_all = _batched_step(TaskWiring(self._wiring, self.task), plants)
        single = CartPoleSwingUpEnv(plants[0], task=self.task)
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.state = np.zeros((num_envs, 4))
        self._motors = np.zeros(num_envs)
        self._positions = np.zeros((num_envs, 2))
        self._readings = np.zeros((num_envs, 4))
        self._steps = np.zeros(num_envs, np.int64)
        self._disturbance_forces = np.zeros((num_envs, self.max_episode_steps))
        self._ended = np.zeros(num_envs, bool)

    def _start(self, which: np.ndarray) -> None:
        for i in np.flatnonzero(which):
            self.state[i] = initial_state(self.initial, self.np_random, self.initial_noise)
            self._disturbance_forces[i] = self.disturbance.forces(self.max_episode_steps, self.dt, self.np_random)
            state, self._readings[i] = rig.reset(None, self.state[i], fixed({}, self.params[i]), self._wiring,
                                                 backend=scalar.FLOAT)
            self._positions[i] = state.positions
        self._steps[which] = 0
        self._motors[which] = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._start(np.ones(self.num_envs, bool))
        self._ended[:] = False
        return observation(self._readings), {"state": self.state.copy()}

    @float64
    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)
        if not np.all(np.isfinite(a)):
            raise InvalidValue(f"every action must be finite, got {shown(a[~np.isfinite(a)][0])}")
        a = np.clip(a, -1.0, 1.0)
        now = np.minimum(self._steps, self.max_episode_steps - 1)
        d = self._disturbance_forces[np.arange(self.num_envs), now]
        out = np.array(self._step_all(self.state, self._motors, self._positions, a[:, None], d))
        nxt, obs, rewards, applied = out[:, :4], out[:, 4:9].astype(np.float32), out[:, 9], out[:, 11]
        self._motors, self._positions = out[:, 12], out[:, 13:15]
        terminated = out[:, 10] > 0
        self._steps += 1
        truncated = ~terminated & (self._steps >= self.max_episode_steps)
        self.state = nxt
        final = {}
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            ended = terminated | truncated
            if ended.any():  # these copies start afresh now; their last observation goes into info
                final = {"final_obs": np.where(ended[:, None], obs, 0.0).astype(np.float32), "_final_obs": ended}
                self._start(ended)
                obs[ended] = observation(self._readings[ended])
        else:
            restart = self._ended
            if restart.any():  # Gymnasium's next-step autoreset: these copies start afresh instead
                self._start(restart)
                obs[restart] = observation(self._readings[restart])
                rewards[restart], terminated[restart], truncated[restart] = 0.0, False, False
            self._ended = terminated | truncated
        info = {"state": self.state.copy(), "force": applied, "disturbance": d, **final}
        return obs, rewards, terminated, truncated, info
