"""The supervisor between a controller and a rig: what may be sent, and when the run must end.

Every command passes it: saturated to the rig's force limit, then the rail's software limit (the guard of
:mod:`invpend.envs.guard`, with the narrower margin of a safety limit rather than a training shield, and the loop's
reaction time counted) ahead of the end stops (within its margin, a command outward is replaced by full force back),
then put in the rig's own unit. Every reading passes it too: a NaN, a fault or watchdog flag of the rig's, an end
switch, or the cart beyond the rail ends the run (:meth:`Supervisor.verdict`), and so does a link silent for
:data:`WATCHDOG_PERIODS` (the loop's clock). What ends a run zeroes the command first (:mod:`invpend.deploy.loop`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from invpend.deploy.protocol import Reading
from invpend.envs.guard import guard
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import CommandScale

__all__ = ["REACTION_PERIODS", "SAFETY_BRAKING", "SAFETY_MARGIN", "SAFETY_SHARE", "WATCHDOG_PERIODS", "Supervisor",
           "software_limit"]

WATCHDOG_PERIODS = 2.5
"""How long a link may be silent, in control periods, before the loop (no reading) or the rig (no command) gives up:
two periods, and half of one for the link's jitter. One lost frame is ridden through; two in a row are not."""
SAFETY_SHARE, SAFETY_MARGIN = 0.1, 0.05
"""The software limit stops the cart this share of the rail's half-length before its end stop (2 cm on a rail of
0.2 m), or this many m where that is less (the paper's 3.5 m): a safety limit that a controller designed for the rail
(the rail-aware swing-up, a policy behind its training guard, whose margin is wider) never meets."""
REACTION_PERIODS = 1.5
"""The periods between a reading and the command it gives acting in full, which the software limit counts as travel
at the cart's speed: the backward-difference velocity is half a period old, the command is held one."""
SAFETY_BRAKING = 0.5
"""The deceleration the software limit counts on, as a share of what the force limit gives the cart and pole."""


@dataclass(frozen=True)
class Supervisor:
    """The limits of one rig: its plant (force limit, rail, masses for the braking distance) and its command's unit."""

    plant: PlantParams
    scale: CommandScale
    guarded: bool = True
    """The rail's software limit acts (``--no-guard`` turns it off: the end switches still stop the run)."""

    @property
    def margin(self) -> float:
        """The software limit's margin before the end stop, in m."""
        return min(SAFETY_SHARE * self.plant.track_limit, SAFETY_MARGIN)

    def command(self, force: float, state: np.ndarray) -> tuple[float, bool]:
        """(the command in the rig's unit for a controller's ``force`` in N at ``state``, whether the software
        limit replaced it). A NaN force commands zero."""
        action = np.clip(force / self.plant.max_force, -1.0, 1.0) if math.isfinite(force) else 0.0
        kept = action
        if self.guarded and np.all(np.isfinite(state[:2])):
            kept = float(software_limit(np.float64(action), state, self.plant, self.margin, np))
        return self.scale.to_unit(float(kept) * self.plant.max_force), kept != action

    def limited(self, force: Any, state: Any, xp: Any) -> Any:
        """The command in the rig's unit for ``force`` at ``state``, over the array namespace ``xp``: what
        :meth:`command` sends, as one expression (a controller exported to C runs it after its law)."""
        action = xp.clip(force / self.plant.max_force, -1.0, 1.0)
        if self.guarded:
            action = software_limit(action, state, self.plant, self.margin, xp)
        return action * (self.plant.max_force / self.scale.gain)

    def verdict(self, reading: Reading, x: float, theta: float) -> str | None:
        """Why the run must end at this reading, or None."""
        if not (math.isfinite(x) and math.isfinite(theta)):
            return "the rig sent a reading that is not a number"
        if reading.flag("fault"):
            return "the rig reports a fault"
        if reading.flag("watchdog"):
            return "the rig's watchdog fired (no command reached it within two periods)"
        for name, side in (("end_low", "negative"), ("end_high", "positive")):
            if reading.flag(name):
                return f"the cart struck the {side} end switch at x = {x:+.3f} m"
        if abs(x) > self.plant.track_limit:
            return f"the cart left the rail: x = {x:+.3f} m beyond +-{self.plant.track_limit:g} m"
        return None


def software_limit(action: Any, state: Any, plant: PlantParams, margin: float, xp: Any) -> Any:
    """The normalised ``action`` after the rail's software limit at ``state`` (x, x_dot, ...): the guard of
    :mod:`invpend.envs.guard` with ``margin`` before the end stop and the loop's reaction counted as travel
    (:data:`REACTION_PERIODS`), and within the margin nothing outward, full force back instead."""
    # the loop acts a period and a half late (the velocity estimate half a period, the command held one): the cart's
    # travel in that time is room it no longer has
    reacting = margin + REACTION_PERIODS * plant.control_period * xp.abs(state[1])
    kept = guard(action, state, plant, xp, reacting, SAFETY_BRAKING)
    outward = (xp.abs(state[0]) >= plant.track_limit - margin) & (kept * state[0] > 0)
    return xp.where(outward, -xp.sign(state[0]), kept)
