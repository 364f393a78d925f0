"""The task's step over the rig's, written once: one transition makes every step of the swing-up task.

:func:`transition` is ``transition(key, state, action, params, wiring) -> (state, obs, reward, terminated,
info)``: the guard of the track's ends where the task has one, the rig's step (:func:`invpend.rig.step.step`), the
task's verdict on it (the Eq. 20 reward and termination, :func:`invpend.envs.task.outcome`), the agent's memory of
its commands and its observation. As Brax's ``acting.actor_step`` makes every transition, this one serves the
compiled training episode and its deterministic episodes (the success check, Q0's rollout), the vector and the
gymnax environments. :func:`invpend.envs.float_transition.float_transition` is its twin for one rig in floats (the
Gymnasium environment); ``tests/envs/test_transition.py`` checks that the two agree to 1e-10.

What is static, known when a loop is traced, is its :class:`TaskWiring`: the rig's stages, the task, and whether
and on which numbers the guard acts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from invpend._jax import jnp
from invpend.envs.guard import GuardNumbers, guard
from invpend.envs.task import TaskConfig, agent_observation, observed_state, outcome, remember
from invpend.rig import step as rig

__all__ = ["TaskState", "TaskWiring", "guarded", "observed_outcome", "start", "transition"]


class TaskState(NamedTuple):
    """What the task remembers from one step to the next: the rig's state and the agent's memory of its commands."""

    rig: rig.RigState
    """The rig's state (:class:`invpend.rig.step.RigState`)."""
    commands: Any
    """The agent's last ``past_commands`` normalised commands, newest first (shape (k,); k = 0 for none)."""


@dataclass(frozen=True)
class TaskWiring:
    """What a loop of the task holds, fixed when it is traced (hashable: a static argument)."""

    rig: rig.Wiring = field(default_factory=rig.Wiring)
    """The rig's stages (:class:`invpend.rig.step.Wiring`)."""
    task: TaskConfig = field(default_factory=TaskConfig)
    """The reward's weights (:class:`invpend.envs.task.TaskConfig`)."""
    guard: Any = None
    """The guard of the track's ends (:mod:`invpend.envs.guard`): None for none; ``"rig"`` to guard on the numbers
    of the rig stepped (each copy its own, drawn or not); or a plant (:class:`~invpend.rig.params.PlantParams`,
    :class:`~invpend.envs.guard.GuardNumbers`) whose numbers it guards on: a rig's software limit knows the nominal
    plant, not the one drawn for an episode."""


def start(rig_state: rig.RigState, past_commands: int) -> TaskState:
    """The task's state at an episode's start: the rig's, and no commands remembered yet (float32 zeros; numpy
    for a rig in floats, whose loop imports no JAX)."""
    xp = np if isinstance(rig_state.plant, np.ndarray) else jnp
    return TaskState(rig_state, xp.zeros(past_commands, np.float32))


def guarded(action: Any, state: TaskState, params: rig.RigParams, wiring: TaskWiring, xp: Any) -> Any:
    """``action`` after the guard of the track's ends where ``wiring`` has one (:attr:`TaskWiring.guard`)."""
    if wiring.guard is None:
        return action
    if wiring.guard == "rig":
        c = params.constants
        numbers: Any = GuardNumbers(c.force_limit, c.cart_mass, c.pole_mass, params.track_limit)
    else:
        numbers = wiring.guard
    return guard(action, state.rig.plant, numbers, xp=xp)


def transition(key: Any, state: TaskState, action: Any, params: rig.RigParams, wiring: TaskWiring,
               disturbance: Any = 0.0) -> tuple[TaskState, Any, Any, Any, dict]:
    """One step of the task: ``(key, state, action, params) -> (state, obs, reward, terminated, info)``, pure for
    ``jit`` and ``vmap``.

    :param key: draws the rig's sensor noise (with :attr:`invpend.rig.step.Wiring.noisy`; None draws none)
    :param action: the normalised command, shape (1,), in [-1, 1] (the caller clips)
    :param params: the rig (:class:`invpend.rig.step.RigParams`); its force limit scales the action
    :param disturbance: a force on the cart in N over the step
    :return: the next state; the agent's observation (the rig's reading and its past commands); the Eq. 20 reward
        and whether the cart left the track; ``info`` with ``action`` (the action applied, after the guard) and
        ``reading`` (what the sensors gave)
    """
    action = guarded(action, state, params, wiring, jnp)
    after, reading = rig.step(key, state.rig, action[0].astype(float) * params.constants.force_limit, params,
                              wiring.rig, disturbance)
    reward, terminated = outcome(after.plant, after.applied, wiring.task, params.track_limit)
    commands = remember(state.commands, action)
    obs = agent_observation(reading, commands)
    return TaskState(after, commands), obs, reward, terminated, {"action": action, "reading": reading}


def observed_outcome(obs: Any, action: Any, force_limit: Any, track_limit: Any, task: TaskConfig) -> tuple[Any, Any]:
    """The task's verdict (:func:`invpend.envs.task.outcome`) on a step known only by the observation it reached
    and its normalised action: a learned model's imagined step (:mod:`invpend.agents.model`). The state is read
    back from the observation's features, the force is the commanded one."""
    return outcome(observed_state(obs), action[..., 0] * force_limit, task, track_limit)
