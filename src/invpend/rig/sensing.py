"""What a controller on a rig knows of the state: encoder counts of x and theta, and velocities estimated
from them.

A rig measures positions only: the cart's encoder counts ``x_resolution`` m, the pole's ``theta_counts``
per revolution (:class:`~invpend.rig.params.PlantParams`), and each position reads as the nearest count.
Velocities are then the controller's own estimate, the backward difference of the last two measured
positions over the control period, (p_k - p_(k-1)) / Ts: an estimate half a period late, whose
quantum is one count per period (for 4,096 counts a revolution, 0.077 rad/s). The first estimate of a run
is zero (the rig starts at rest).

The estimator belongs to the controller, not to the plant, and a closed loop runs it for every controller
alike (classical laws and policies) whenever the plant has an encoder, or the policy was trained with
one: the comparison is fair, and a policy's export holds the same estimator (:mod:`invpend.export`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from invpend._jax import namespace
from invpend.rig.params import CONTROL_PERIOD, PlantParams

__all__ = ["estimated_state", "estimates_for", "read_positions", "sense", "uses_encoders"]



def _nearest_count(value: Any, resolution: Any) -> Any:
    # resolution 0 (exact) divides by the smallest positive float, not by zero, and multiplies back by 0
    xp = namespace(value)
    steps = xp.round(value / xp.maximum(resolution, 1e-300))
    return xp.where(resolution > 0, steps * resolution, value)


def read_positions(state: Any, c: Any) -> Any:
    """(x, theta) as the encoders read them: each the nearest count (exact where a resolution is 0 or inf).

    :param state: (x, x_dot, theta, theta_dot), possibly with sensor noise already added
    :param c: the plant's constants (:func:`invpend.rig.plant.constants`): ``x_resolution``, ``theta_counts``
    """
    return namespace(state).stack([_nearest_count(state[0], c.x_resolution),
                             _nearest_count(state[2], 2 * math.pi / c.theta_counts)])


def estimated_state(previous: Any, positions: Any, dt: float = CONTROL_PERIOD) -> Any:
    """The state a controller works with: the measured positions and their backward differences,
    (x, (x - x_prev)/dt, theta, (theta - theta_prev)/dt)."""
    xp = namespace(positions)
    # XLA divides by a constant period as it multiplies by the period's reciprocal, and numpy does so here: one rig in
    # floats then estimates as the compiled loops do, bit for bit
    rate = (positions - previous) * (1.0 / dt) if xp is np else (positions - previous) / dt
    return xp.stack([positions[0], rate[0], positions[1], rate[1]])


def sense(previous: Any, state: Any, c: Any, dt: float = CONTROL_PERIOD) -> tuple[Any, Any]:
    """One reading and estimate: (the state a controller works with, the reading to keep for the next one)
    from the encoders' reading of ``state`` and the ``previous`` reading."""
    now = read_positions(state, c)
    return estimated_state(previous, now, dt), now


def uses_encoders(plant: PlantParams, variables: Iterable[str] = ()) -> bool:
    """Velocities are estimated: the plant has an encoder, or one of ``variables`` (the names of drawn or
    mapped quantities) is an encoder's resolution."""
    return plant.has_encoders or any(name in ("x_resolution", "theta_counts") for name in variables)


def estimates_for(controller: object, plant: PlantParams, variables: Iterable[str] = ()) -> bool:
    """A closed loop gives ``controller`` estimated velocities: the plant (or one of ``variables``, the names
    of drawn or mapped quantities) has an encoder, or the controller is a policy trained on estimates."""
    return uses_encoders(plant, variables) or getattr(controller, "estimates_velocities", False)
