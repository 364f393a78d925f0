"""The swing-up task of the paper (section 4.1) and the MathWorks example: observation, reward,
termination, initial states and behavioural success, as pure functions shared by the environment, the
compiled training loop and the evaluation (``docs/task.md`` defines each).

Functions that take arrays work on numpy and JAX arrays alike, so the same code runs eagerly in the
evaluation and traced inside the compiled training episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from invpend._jax import jax, jnp, namespace
from invpend.errors import InvalidValue, is_real, real_number, shown
from invpend.rig.params import CONTROL_PERIOD, PlantParams

MAX_STEPS = 1_000_000
"""The longest episode, in steps (5.6 hours at 20 ms): a training episode's buffers are as long."""

OBSERVATION = ("sin(theta)", "cos(theta)", "theta_dot", "x", "x_dot")
"""The names of the observation's values, in order (:func:`observation`)."""
OBS_DIM = len(OBSERVATION)
"""The observation's size; an agent with ``past_commands = k`` sees ``OBS_DIM + k`` values."""

INITIAL_STATES = ("hanging", "upright", "tilted", "random-hanging", "random-upright", "anywhere")
"""Where an episode starts, at rest: see :func:`initial_state`."""

TILT = 0.1
"""The 'tilted' start's angle (rad): a balance controller's test starts from there, not exactly upright, where
a controller has nothing to do (*ours*)."""
BALANCE_ANGLE = 0.2
"""|theta| below this (rad) counts as balanced: in behavioural success and in the balance phase."""
SUCCESS_WITHIN = 5.0
"""Behavioural success: the pole must be balanced by this time (s) and stay so to the end."""


@dataclass(frozen=True)
class TaskConfig:
    """The reward's weights and the episode's length in seconds (the track limit and the control period are the
    plant's, :attr:`~invpend.rig.params.PlantParams.track_limit` and
    :attr:`~invpend.rig.params.PlantParams.control_period`).

    The reward is paper Eq. 20: ``r_t = -scale * (theta_weight*theta_t^2 + x_weight*x_t^2 +
    force_weight*u_{t-1}^2) - out_of_track_penalty * B_t``, theta wrapped to (-pi, pi].
    """

    duration: float = 25.0
    """An episode's length in s before truncation: 25 s (MathWorks example), 1250 steps at the paper's 20 ms. Its
    steps are this over the plant's control period (:meth:`steps`)."""
    reward_scale: float = 0.1
    """The factor 0.1 of Eq. 20."""
    theta_weight: float = 5.0
    """Weight of theta^2 in Eq. 20."""
    x_weight: float = 1.0
    """Weight of x^2 in Eq. 20."""
    force_weight: float = 0.05
    """Weight of u^2 in Eq. 20."""
    out_of_track_penalty: float = 100.0
    """Subtracted on the step the cart leaves the track (B_t of Eq. 20)."""

    @property
    def weights(self) -> tuple[float, float, float, float, float]:
        """(reward_scale, theta_weight, x_weight, force_weight, out_of_track_penalty): the reward's numbers, the form
        a compiled verdict takes (:func:`verdict_over`)."""
        return (self.reward_scale, self.theta_weight, self.x_weight, self.force_weight, self.out_of_track_penalty)

    def steps(self, period: float) -> int:
        """The episode's steps at the control period ``period``: :attr:`duration` over it, at least one, at most
        :data:`MAX_STEPS` (:class:`~invpend.errors.InvalidValue` beyond)."""
        steps = max(1, int(round(self.duration / period)))
        if steps > MAX_STEPS:
            raise InvalidValue(f"an episode of {self.duration:g} s at {period:g} s a step is {steps} steps; at most "
                               f"{MAX_STEPS}")
        return steps

    def __post_init__(self) -> None:
        if not is_real(self.duration) or not (math.isfinite(self.duration) and self.duration > 0):
            raise InvalidValue(f"duration must be a positive number of seconds, got {shown(self.duration)}")
        object.__setattr__(self, "duration", float(self.duration))
        for name in ("reward_scale", "theta_weight", "x_weight", "force_weight", "out_of_track_penalty"):
            value = getattr(self, name)
            object.__setattr__(self, name, real_number(name, value))


def wrap_angle(theta: Any) -> Any:
    """theta wrapped to (-pi, pi]; works on numpy and JAX arrays alike."""
    xp = namespace(theta)
    return (_WRAP[xp] if xp in _WRAP else wrap_over(xp))(theta)


def wrap_over(xp: Any) -> Any:
    """:func:`wrap_angle` over the array namespace ``xp``: numba compiles it over numpy for the float twin of the
    transition (:mod:`invpend.envs.float_transition`)."""

    def wrap(theta: Any) -> Any:
        return math.pi - xp.mod(math.pi - theta, 2 * math.pi)

    return wrap


def angle_wrapped(state: Any) -> Any:
    """The state (x, x_dot, theta, theta_dot) with theta wrapped by :func:`wrap_angle`: the error from upright that a
    balance law feeds back. A copy for numpy, as JAX's arrays are."""
    if namespace(state) is np:
        wrapped = np.array(state, dtype=np.float64)
        wrapped[2] = wrap_angle(wrapped[2])
        return wrapped
    return state.at[2].set(wrap_angle(state[2]))


def observation(state: Any) -> Any:
    """[sin theta, cos theta, theta_dot, x, x_dot] (:data:`OBSERVATION`, float32)."""
    xp = namespace(state)
    features = list(_FEATURES[xp](state))
    if xp is np and state.ndim == 1:  # one state of the environment: stacking numpy scalars costs microseconds
        return np.array(features, dtype=np.float32)
    return xp.stack(features, axis=-1).astype(xp.float32)


def observed_state(obs: Any) -> Any:
    """The state (x, x_dot, theta, theta_dot) an :func:`observation` shows (theta wrapped), along its last axis: the
    inverse of its features, on numpy and JAX arrays alike."""
    xp = namespace(obs)
    return xp.stack([obs[..., 3], obs[..., 4], xp.arctan2(obs[..., 0], obs[..., 1]), obs[..., 2]], axis=-1)


def features_over(xp: Any) -> Any:
    """The observation's features of a state (or of a batch, along its last axis), in the order of
    :data:`OBSERVATION`, over the array namespace ``xp``: numba compiles it over numpy for the float twin of the
    transition (:mod:`invpend.envs.float_transition`)."""

    def features(state: Any) -> Any:
        theta = state[..., 2]
        return xp.sin(theta), xp.cos(theta), state[..., 3], state[..., 0], state[..., 1]

    return features


def agent_observation(state: Any, commands: Any) -> Any:
    """The :func:`observation` followed by the agent's last commands (normalised, newest first; shape (k,)):
    what an agent with ``past_commands = k`` sees. With k = 0 it is the observation itself."""
    obs = observation(state)
    return jnp.concatenate([obs, commands.astype(obs.dtype)], axis=-1) if commands.shape[-1] else obs


def remember(commands: Any, action: Any) -> Any:
    """The last commands with ``action`` (normalised) pushed in front and the oldest dropped."""
    return jnp.concatenate([jnp.reshape(action, (1,)).astype(commands.dtype), commands])[:commands.shape[0]]


def off_track(x: Any, track_limit: Any) -> Any:
    """The off-track rule, written once: the cart at ``x`` is beyond the track's end, |x| > track_limit. Plain
    arithmetic on numpy, JAX and float values; numba compiles it for the float transition."""
    return abs(x) > track_limit


def out_of_track(state: Any, track_limit: float = PlantParams.track_limit) -> Any:
    """Whether the cart of ``state`` (x, x_dot, theta, theta_dot; any leading axes) is beyond the track's end."""
    return off_track(state[..., 0], track_limit)


def reward(next_state: Any, applied_force: Any, task: TaskConfig, track_limit: float = PlantParams.track_limit) -> Any:
    """Eq. 20 for the state reached after applying ``applied_force`` over one step (u_{t-1} of Simulink)."""
    return outcome(next_state, applied_force, task, track_limit)[0]


def outcome(next_state: Any, applied_force: Any, task: TaskConfig, track_limit: float) -> Any:
    """The task's verdict on one step of the rig (:func:`invpend.rig.step.step`), from the state it reached and the
    force that acted: (the Eq. 20 reward, terminated). Pure, on numpy and JAX values alike."""
    xp = namespace(next_state, applied_force)
    return _VERDICT[xp](next_state[..., 0], next_state[..., 2], applied_force, task.weights, track_limit)


def verdict_over(xp: Any, wrap: Any, beyond: Any = off_track) -> Any:
    """:func:`outcome`'s arithmetic over the array namespace ``xp``, the angle's wrap (:func:`wrap_over`'s) and the
    off-track rule (:func:`off_track`), from the cart's position, the pole's angle, the force that acted and the
    reward's weights (:attr:`TaskConfig.weights`): numba compiles it over numpy for the float twin of the transition
    (:mod:`invpend.envs.float_transition`), so the reward is written once."""

    def verdict(x: Any, theta: Any, applied_force: Any, weights: Any, track_limit: Any) -> Any:
        scale, theta_weight, x_weight, force_weight, penalty = weights
        theta = wrap(theta)
        cost = theta_weight * theta**2 + x_weight * x**2 + force_weight * applied_force**2
        off = beyond(x, track_limit)
        return -scale * cost - penalty * off, off

    return verdict


_WRAP = {np: wrap_over(np), jnp: wrap_over(jnp)}
_FEATURES = {np: features_over(np), jnp: features_over(jnp)}
_VERDICT = {xp: verdict_over(xp, wrap) for xp, wrap in _WRAP.items()}


def initial_state(kind: str, rng: Any = None, noise: float = 0.05) -> Any:
    """A starting state (x, x_dot, theta, theta_dot) at rest.

    :param kind: 'hanging' (theta = pi), 'upright' (theta = 0), 'tilted' (theta = :data:`TILT`),
        'random-hanging' / 'random-upright'
        (each of the four state variables perturbed by U(-noise, noise), *ours*), or 'anywhere' (theta
        uniform on the circle, *ours*: a curriculum for training)
    :param rng: the source of the random kinds: a numpy ``Generator`` (a numpy array is returned) or a
        JAX PRNG key (a JAX array, traceable inside ``jit``); None draws from a fresh numpy generator
    :param noise: half-width of the uniform perturbation
    """
    if kind not in INITIAL_STATES:
        raise InvalidValue(f"unknown initial state {kind!r}; choose from {', '.join(INITIAL_STATES)}")
    use_jax = rng is not None and not isinstance(rng, np.random.Generator)
    xp = jnp if use_jax else np
    if not use_jax and kind in ("random-hanging", "random-upright", "anywhere"):
        rng = rng if rng is not None else np.random.default_rng()

    def uniform(low: Any, high: Any, shape: Any) -> Any:
        if use_jax:
            return jax.random.uniform(rng, shape, float, low, high)
        return rng.uniform(low, high, size=shape)

    theta = math.pi if kind.endswith("hanging") else TILT if kind == "tilted" else 0.0
    if kind == "anywhere":
        theta = uniform(-math.pi, math.pi, ())
    state = xp.array([0.0, 0.0, theta, 0.0], dtype=float if use_jax else np.float64)
    if kind.startswith("random"):
        state = state + uniform(-noise, noise, (4,))
    return state


def balance_start(theta_wrapped: Any, angle: float = BALANCE_ANGLE) -> Any:
    """Index of the first sample from which |theta| < angle holds to the end; ``len(theta)`` if the last
    sample is outside. Works on numpy and JAX arrays (theta already wrapped)."""
    xp = namespace(theta_wrapped)
    outside = xp.abs(theta_wrapped) >= angle
    index = xp.arange(theta_wrapped.shape[0])
    return xp.max(xp.where(outside, index, -1)) + 1


def behavioural_success(states: Any, track_limit: float = PlantParams.track_limit, angle: float = BALANCE_ANGLE,
                        within: float = SUCCESS_WITHIN, dt: float = CONTROL_PERIOD) -> Any:
    """Behavioural success of one deterministic episode, from its states (the initial one included, one every
    control period ``dt``): the cart never leaves the track, and |theta| < ``angle`` from ``within`` seconds at the
    latest to the end."""
    xp = namespace(states)
    off = xp.any(off_track(states[:, 0], track_limit))
    start = balance_start(wrap_angle(states[:, 2]), angle)
    return (~off) & (start <= int(round(within / dt))) & (start < states.shape[0])
