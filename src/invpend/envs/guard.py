"""A guard of the track's ends for training episodes (*ours*, an option): the software limit a real cart-pole rig
has, as a shield in the sense of Alshiekh et al., "Safe reinforcement learning via shielding", AAAI 2018.

Where the cart, moving toward an end, could no longer stop before it while braking at a fraction of what the
force limit gives the whole mass, the command is replaced by full force toward the centre. The training
episodes then rarely leave the track, so that each holds a full episode of data instead of the hundred steps
in which random or early commands drive the cart off. The agent learns from the command applied; the success
check and every evaluation run its policy without the guard.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np

from invpend._jax import jnp

__all__ = ["BRAKING", "MARGIN", "MARGIN_SHARE", "RECORD", "GuardNumbers", "deceleration", "guard", "guard_record",
           "rail_margin", "recorded_guard", "recorded_numbers"]

BRAKING = 0.5
"""The deceleration the guard counts on, as a fraction of the force limit over the cart's and the pole's mass:
the swinging pole pulls on the cart by up to about a third of the force limit."""
MARGIN = 0.2
"""The distance (m) before the track's end at which the guarded cart should stand still: more than one control
period's travel at 5 m/s ..."""
MARGIN_SHARE = 0.25
"""... or this share of the rail's half-length where that is less: on a short rail a fixed 0.2 m left the cart
nothing (a rail of 0.4 m either side of a real rig's centre, a margin of 0.2 m, guarded every outward move), and
it moves slower there."""


class GuardedPlant(Protocol):
    """What the guard reads of a plant: a :class:`~invpend.rig.params.PlantParams`, or its traced numbers."""

    @property
    def force_limit(self) -> Any: ...
    @property
    def cart_mass(self) -> Any: ...
    @property
    def pole_mass(self) -> Any: ...
    @property
    def track_limit(self) -> Any: ...


class GuardNumbers(NamedTuple):
    """A :class:`GuardedPlant` from numbers (traced ones, say, where the plant's constants and rail come apart)."""

    force_limit: Any
    cart_mass: Any
    pole_mass: Any
    track_limit: Any


def rail_margin(track_limit: Any, xp=jnp) -> Any:
    """The guard's margin on a rail of half-length ``track_limit``: :data:`MARGIN`, or :data:`MARGIN_SHARE` of a
    short rail."""
    return xp.minimum(MARGIN, MARGIN_SHARE * track_limit)


def deceleration(plant: GuardedPlant, braking: Any = BRAKING) -> Any:
    """The deceleration (m/s^2) the guard counts on: ``braking`` of what the force limit gives cart and pole."""
    return braking * plant.force_limit / (plant.cart_mass + plant.pole_mass)


def guard(action, state, plant: GuardedPlant, xp=jnp, margin: Any = None, braking: Any = BRAKING):
    """``action`` (normalised, shape (1,) or a number), or full force toward the centre where the cart at ``state``
    (x, x_dot, theta, theta_dot) moves outward and its braking distance (at ``braking``: :data:`BRAKING`) reaches
    the track's end less ``margin`` (m; by default :data:`MARGIN`, or :data:`MARGIN_SHARE` of a short rail).

    :param xp: the array module, ``jax.numpy`` (in the compiled episode) or ``numpy`` (the Gymnasium wrapper
        :class:`invpend.envs.gym_env.TrackGuard`)
    """
    x, v = state[0], state[1]
    if margin is None:
        margin = rail_margin(plant.track_limit, xp)
    room = plant.track_limit - margin - xp.abs(x)
    guarded = (x * v > 0) & (v * v >= 2.0 * deceleration(plant, braking) * room)
    return xp.where(guarded, -xp.sign(v) * xp.ones_like(action), action).astype(action.dtype)


RECORD = (*GuardNumbers._fields, "margin", "braking")
"""The fields of a policy file's ``guard`` (:func:`guard_record`)."""


def guard_record(plant: GuardedPlant) -> dict:
    """What a policy file records of the guard deployed with it (``TrainConfig.policy_guard``): the numbers it
    guards on, its margin and its braking, as floats."""
    numbers = {name: float(getattr(plant, name)) for name in GuardNumbers._fields}
    return numbers | {"margin": float(rail_margin(numbers["track_limit"], np)), "braking": BRAKING}


def recorded_numbers(record: dict) -> tuple[GuardNumbers, float, float]:
    """(the plant's numbers, the margin, the braking) of a policy file's ``guard`` (:func:`guard_record`)."""
    return (GuardNumbers(*(float(record[name]) for name in GuardNumbers._fields)), float(record["margin"]),
            float(record["braking"]))


def recorded_guard(record: dict):
    """``(action, state, xp) -> action``: the guard of a policy file's record (:func:`guard_record`)."""
    numbers, margin, braking = recorded_numbers(record)
    return lambda action, state, xp=jnp: guard(action, state, numbers, xp, margin, braking)
