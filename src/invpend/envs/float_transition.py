"""The task's transition for one rig in floats: the twin of :func:`invpend.envs.transition.transition` that the
Gymnasium environment steps, where a compiled JAX call per step would cost more in dispatch than in arithmetic.

The rig's step is :func:`invpend.rig.step.advance` over the float backend (:data:`invpend.rig.scalar.FLOAT`:
its actuator and plant compiled by numba); the task's verdict and observation are the task's own code
(:func:`invpend.envs.task.verdict_over`, :func:`~invpend.envs.task.features_over`) compiled by numba over numpy,
in one call. ``tests/envs/test_transition.py`` checks that the twin and the transition agree to 1e-10.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from invpend.envs import task
from invpend.envs.transition import TaskState, TaskWiring, guarded
from invpend.rig import scalar
from invpend.rig import step as rig

__all__ = ["float_transition"]

_verdict = numba.njit(cache=True)(task.verdict_over(np, numba.njit(cache=True)(task.wrap_over(np)),
                                                    numba.njit(cache=True)(task.off_track)))
_features = numba.njit(cache=True)(task.features_over(np))


@numba.njit(cache=True)
def _judged(plant: np.ndarray, reading: np.ndarray, applied: float, weights: tuple, track_limit: float
            ) -> tuple[float, bool, np.ndarray]:
    reward, terminated = _verdict(plant[0], plant[2], applied, weights, track_limit)
    obs = np.empty(len(task.OBSERVATION), np.float32)
    for i, value in enumerate(_features(reading)):
        obs[i] = value
    return reward, terminated, obs


def float_transition(state: TaskState, action: float, params: rig.RigParams, wiring: TaskWiring, force_limit: float,
                     disturbance: float = 0.0, noise: Any = None) -> tuple[TaskState, Any, float, bool, dict]:
    """:func:`~invpend.envs.transition.transition` for one rig in floats, with the sensors' noise given.

    :param action: the normalised command, a float in [-1, 1]
    :param params: one rig in floats (:func:`invpend.rig.scalar.float_rig`)
    :param force_limit: the rig's force limit as a float (``params.constants.force_limit``, read once)
    :param noise: the sensors' error on each state variable, shape (4,), or None
    :return: as the transition's: the next state, the observation (float32), the reward, terminated, ``info``
    """
    if wiring.guard is not None:
        action = float(guarded(np.array([action], np.float32), state, params, wiring, np)[0])
    after, reading = rig.advance(state.rig, action * force_limit, params, wiring.rig, disturbance, noise,
                                 scalar.FLOAT)
    reward, terminated, obs = _judged(after.plant, reading, float(after.applied), wiring.task.weights,
                                      float(params.track_limit))
    return TaskState(after, state.commands), obs, reward, terminated, {"action": action, "reading": reading}
