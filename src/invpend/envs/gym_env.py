"""The Gymnasium environment: swing-up and balance of the paper's cart-pole.

Registered as ``invpend/CartPoleSwingUp-v0`` when ``invpend`` is imported, with a native vector form for
``gym.make_vec`` (:mod:`invpend.envs.vector_env`). One copy steps the plant's equations compiled by numba
(:mod:`invpend.rig.scalar`): a compiled JAX call per step would cost more in dispatch than in arithmetic.
"""

from __future__ import annotations

import math
import sys
from types import FrameType
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from invpend.envs.float_transition import float_transition
from invpend.envs.guard import guard
from invpend.envs.render import draw_cart_pole
from invpend.envs.task import INITIAL_STATES, MAX_STEPS, TaskConfig, initial_state, observation
from invpend.envs.transition import TaskWiring, start
from invpend.errors import InvalidValue, real_number, shown, whole_number
from invpend.rig import scalar
from invpend.rig import step as rig
from invpend.rig.disturbances import Disturbance, NoDisturbance
from invpend.rig.params import CONTROL_PERIOD, PlantParams

MAX_EPISODE_STEPS = MAX_STEPS
"""The longest episode an environment takes (5.6 hours of 20 ms steps): its disturbance is drawn ahead."""


def check_episode(initial: str, initial_noise: float, max_episode_steps: int | None,
                  task: TaskConfig | None, period: float = CONTROL_PERIOD) -> tuple[float, int]:
    """The environments' shared arguments checked: (the initial noise, the episode's steps, by default the task's
    duration at the control period ``period``)."""
    if initial not in INITIAL_STATES:
        raise InvalidValue(f"unknown initial state {initial!r}; choose from {', '.join(map(str, INITIAL_STATES))}")
    if task is not None and not isinstance(task, TaskConfig):
        raise InvalidValue(f"task must be a TaskConfig, got {shown(task)}")
    steps = (task or TaskConfig()).steps(period) if max_episode_steps is None else max_episode_steps
    steps = whole_number("max_episode_steps", steps, 1, MAX_EPISODE_STEPS)
    check_horizon(steps, task, period)
    return real_number("initial_noise", initial_noise), steps


def check_horizon(steps: int, task: TaskConfig | None, period: float, whose: str = "") -> None:
    """Refuse an episode's ``steps`` that disagree with the duration the ``task`` was given (one other than the
    default's) at the control ``period``: the two ways of saying how long an episode lasts, said differently."""
    if task is None or task.duration == TaskConfig().duration or steps == task.steps(period):
        return
    raise InvalidValue(f"max_episode_steps={steps}{whose} and the task's duration of {task.duration:g} s "
                       f"({task.steps(period)} steps at {period * 1000:g} ms) disagree: give one of them")


def _outer_time_limit(env: gym.Env) -> int | None:
    """The steps of a Gymnasium ``TimeLimit`` wrapped around ``env`` (``gym.make``'s ``max_episode_steps``), found
    among the callers of its ``reset``, or None: Gymnasium keeps that horizon on the wrapper, and the spec the
    environment itself sees holds the registered one (none: the rig's period sets it)."""
    frame: FrameType | None = sys._getframe(2)
    while frame is not None:
        wrapper = frame.f_locals.get("self")
        if isinstance(wrapper, TimeLimit) and wrapper.unwrapped is env:
            return int(wrapper._max_episode_steps)
        frame = frame.f_back
    return None


class CartPoleSwingUpEnv(gym.Env):
    """Swing the pole up from hanging and balance it, on the paper's cart-pole (``docs/task.md``).

    ## Action space
    ``Box(-1, 1, (1,), float32)``: the force on the cart as a fraction of ``force_limit`` (15 N).
    Values outside [-1, 1] are clipped.

    ## Observation space
    ``Box(float32)`` of 5 values: ``[sin theta, cos theta, theta_dot, x, x_dot]`` with theta = 0 upright
    and theta > 0 leaning the pole's top towards +x; theta_dot in rad/s, x in m, x_dot in m/s.

    ## Reward
    Paper Eq. 20: ``r = -0.1 (5 theta^2 + x^2 + 0.05 u^2) - 100 B`` from the state reached by the step
    and the force u applied during it, theta wrapped to (-pi, pi], B = 1 on the step the cart leaves
    the track. About -6,170 an episode for never swinging up; -120 to -200 for a good swing-up.

    ## Starting state
    At rest with x = 0 and the pole hanging (theta = pi) by default; ``initial`` may be 'upright',
    'random-hanging' / 'random-upright' (every variable perturbed by U(-initial_noise, initial_noise)) or
    'anywhere' (theta uniform on the circle). The random starts draw from the environment's generator, so
    ``reset(seed=...)`` varies them (and repeats them for a seed); 'hanging' and 'upright' are the same state
    whatever the seed.

    ## Episode end
    Terminated on the step where |x| > ``params.track_limit`` (3.5 m). Truncated after ``max_episode_steps``
    steps (default 1250: 25 s at 20 ms); the cut is a time limit, not a terminal state.

    ## Arguments
    :param params: the plant (:class:`~invpend.rig.params.PlantParams`, Table 1 by default), with the effects of
        real rigs it sets: dry friction on the cart, and the actuator's dead zone and lag between the action
        and the force (:mod:`invpend.rig.actuator`; ``info["force"]`` is the force that acted)
    :param disturbance: force on the cart (:mod:`invpend.rig.disturbances`; none by default); a random
        source with ``seed=None`` draws anew each episode from the environment's generator
    :param initial: one of 'hanging', 'upright', 'random-hanging', 'random-upright', 'anywhere'
    :param initial_noise: half-width of the random initial perturbation
    :param task: reward weights (:class:`~invpend.envs.task.TaskConfig`)
    :param max_episode_steps: steps before truncation (defaults to the task's duration at the plant's control
        period, ``task.steps(params.control_period)``: 1250 at 20 ms, 5000 on a 5 ms rig). ``gym.make`` takes a
        keyword of this name for itself, for its ``TimeLimit``: an environment made so leaves the truncation to that
        wrapper, so ``gym.make(ENV_ID, max_episode_steps=N)`` gives episodes of N steps, longer than the task's too
        (the disturbance is drawn further as the episode goes on), and ``max_episode_steps=-1`` endless ones. Given
        with a task of another duration than the default's, the two must agree
    :param render_mode: None or 'rgb_array'
    :param obs_noise: standard deviation of the sensors' Gaussian noise on each state variable (0: none)
    :param action_delay: whole steps between an action and its force (0 to 3)
    :param rig_file: a rig file (``invpend identify`` writes one): its plant as ``params``

    The rig's encoders (``params.x_resolution``, ``params.theta_counts``) quantise the observed positions, and the
    observed velocities are then estimated from them (:mod:`invpend.rig.sensing`); ``info["state"]`` is the true
    state. The step is :func:`invpend.rig.step.step` on one rig in floats (:data:`invpend.rig.scalar.FLOAT`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / CONTROL_PERIOD))}

    def __init__(
        self,
        params: PlantParams | None = None,
        disturbance: Disturbance | None = None,
        initial: str = "hanging",
        initial_noise: float = 0.05,
        task: TaskConfig | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        obs_noise: float = 0.0,
        action_delay: int = 0,
        rig_file: str | None = None,
    ):
        if rig_file is not None:
            if params is not None:
                raise InvalidValue("give params or rig_file (a rig file whose plant is the params), not both")
            from invpend.rig.rigfile import load_rig

            params = load_rig(rig_file).plant
        self.params = params if params is not None else PlantParams()
        self._rig_params, rig_wiring = scalar.float_rig(self.params, obs_noise, action_delay)  # checks them
        self.initial_noise, self.max_episode_steps = check_episode(initial, initial_noise, max_episode_steps, task,
                                                                   rig_wiring.dt)
        self._own_limit = max_episode_steps is not None  # given: truncate there, even inside gym.make's TimeLimit
        self._given_task = task
        self._outer_limit = False  # gym.make's TimeLimit truncates instead: found at reset
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidValue(f"unsupported render_mode {render_mode!r}; choose 'rgb_array' or None")
        if disturbance is not None and not isinstance(disturbance, Disturbance):
            raise InvalidValue(f"disturbance must be a Disturbance of invpend.rig.disturbances, "
                               f"got {shown(disturbance)}")
        self.task = task if task is not None else TaskConfig()
        self.disturbance = disturbance if disturbance is not None else NoDisturbance()
        self.initial = initial
        self.render_mode = render_mode
        self.dt = rig_wiring.dt
        self.metadata = {**self.metadata, "render_fps": int(round(1 / self.dt))}
        self._wiring = TaskWiring(rig_wiring, self.task)
        self._force_limit = float(self._rig_params.constants.force_limit)
        # Unbounded entries get float32's largest value, as Gymnasium's CartPole does: an infinite
        # bound makes check_env warn and some libraries' normalisers fail.
        big = np.finfo(np.float32).max
        high = np.array([1.0, 1.0, big, big, big], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._task = start(rig.reset(None, initial_state("hanging"), self._rig_params, rig_wiring,
                                     backend=scalar.FLOAT)[0], 0)
        self._steps = 0
        self._disturbance_forces = np.zeros(self.max_episode_steps)

    @property
    def state(self) -> np.ndarray:
        """The plant's true state (x, x_dot, theta, theta_dot); setting it moves the plant there."""
        return self._task.rig.plant

    @state.setter
    def state(self, value: np.ndarray) -> None:
        self._task = self._task._replace(rig=self._task.rig._replace(plant=np.asarray(value, dtype=np.float64)))

    def _noise(self) -> np.ndarray | None:
        return (self._rig_params.obs_noise * self.np_random.standard_normal(4)) if self._wiring.rig.noisy else None

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        outer = None if self._own_limit else _outer_time_limit(self)
        if outer is not None:
            check_horizon(outer, self._given_task, self.dt, " (gym.make's)")
        self._outer_limit = outer is not None
        at = initial_state(self.initial, self.np_random, self.initial_noise)
        self._steps = 0
        self._disturbance_forces = np.asarray(
            self.disturbance.forces(self.max_episode_steps, self.dt, self.np_random), dtype=np.float64
        )
        rig_state, reading = rig.reset(None, at, self._rig_params, self._wiring.rig, self._noise(), scalar.FLOAT)
        self._task = self._task._replace(rig=rig_state)
        return np.asarray(observation(reading), dtype=np.float32), {"state": self.state.copy()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        try:
            values = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidValue(f"the action must be a number in [-1, 1] (shape (1,)), got {shown(action)}") from None
        if values.size != 1:
            raise InvalidValue(f"the action must hold one value (shape (1,)), got shape {values.shape}")
        a = float(values.reshape(-1)[0])
        if not math.isfinite(a):
            raise InvalidValue(f"the action must be finite, got {shown(a)}")
        a = min(max(a, -1.0), 1.0)
        if self._steps >= len(self._disturbance_forces):
            self._draw_further()
        d = float(self._disturbance_forces[self._steps])
        # the task's transition in floats, the rig's actuator and plant compiled by numba: a JAX call per step would
        # cost more in dispatch than the step's arithmetic (the vector environment batches the JAX transition instead)
        self._task, obs, r, terminated, _ = float_transition(self._task, a, self._rig_params, self._wiring,
                                                             self._force_limit, d, self._noise())
        self._steps += 1
        terminated = bool(terminated)
        truncated = (not terminated) and self._steps >= self._limit()
        applied = float(self._task.rig.applied)
        info = {"state": self.state.copy(), "force": applied, "disturbance": d}
        return obs, float(r), terminated, truncated, info

    def _limit(self) -> float:
        """Where this environment truncates an episode itself: at ``max_episode_steps`` (the task's duration at the
        rig's period unless given), unless ``gym.make`` was given a horizon for its ``TimeLimit``: then that
        truncates, wherever it was asked to."""
        return math.inf if self._outer_limit else self.max_episode_steps

    def _draw_further(self) -> None:
        """The disturbance of an episode that outlasts the task's horizon, drawn on: a seeded source continues as it
        would have been drawn at once, one drawn from the environment's generator goes on drawing from it."""
        n = len(self._disturbance_forces)
        if 2 * n > MAX_EPISODE_STEPS:
            raise InvalidValue(f"an episode longer than {MAX_EPISODE_STEPS} steps is not taken: reset it")
        more = np.asarray(self.disturbance.forces(2 * n, self.dt, self.np_random), dtype=np.float64)[n:]
        self._disturbance_forces = np.concatenate([self._disturbance_forces, more])

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return draw_cart_pole(self.state, self.params)


class TrackGuard(gym.Wrapper):
    """The guard of the track's ends (:mod:`invpend.envs.guard`) over a :class:`CartPoleSwingUpEnv`, for training with
    another library: where the cart could no longer stop before an end, full force toward the centre replaces the
    action. ``info["action"]`` is the action applied and ``info["guarded"]`` whether the guard replaced it.

    A library's learner stores the action it chose, not the one applied, so to it the guard is part of the
    environment's dynamics; invpend's own trainer (``--track-guard``) stores the applied one. Train on the wrapped
    environment and check the policy on an unwrapped one, as invpend's success check does.

    :param env: a :class:`CartPoleSwingUpEnv`, possibly inside Gymnasium's wrappers (``gym.make(ENV_ID)``)
    """

    def __init__(self, env: gym.Env):
        if not isinstance(env.unwrapped, CartPoleSwingUpEnv):
            raise InvalidValue(f"TrackGuard wraps invpend's CartPoleSwingUpEnv, not {type(env.unwrapped).__name__}")
        super().__init__(env)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict]:
        chosen = np.clip(np.asarray(action, dtype=np.float32).reshape(1), -1.0, 1.0)
        base: CartPoleSwingUpEnv = self.env.unwrapped  # type: ignore[assignment]  # checked in __init__
        applied = guard(chosen, base.state, base.params, xp=np)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        return obs, reward, terminated, truncated, {**info, "action": applied, "guarded": bool(applied[0] != chosen[0])}
