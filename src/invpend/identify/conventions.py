"""A log's conventions read, or refused in one line, before any fit: invpend counts theta in rad, 0 upright and pi
hanging, positive towards +x, and x in m positive where a positive command pushes the cart.

What the rows alone tell is read from them (an angle wrapped to +-pi by an atan2 encoder, unwrapped); what the physics
tells is read from the log's own motion (:mod:`invpend.identify.regression`): the cart accelerates with the command,
the pole's top is pulled towards the side it leans to when upright and swings against the cart's acceleration when
hanging. A log that breaks one of these is refused with what to change, for a fit of it would be confident and wrong.
"""

from __future__ import annotations

import math

import numpy as np

from invpend.errors import InvalidValue
from invpend.identify.log import RigLog
from invpend.identify.regression import regress
from invpend.rig.params import PlantParams

__all__ = ["check_senses", "check_sensors", "check_twice", "unwrapped"]

STUCK_COUNTS = 2
"""A pole's sensor that moves by no more than this many counts while the cart moves is stuck (or not connected)."""
MOVING_CART = 0.01
"""m: how far the cart must travel for a still pole's sensor to count as stuck."""


def unwrapped(log: RigLog, where: str) -> tuple[RigLog, str | None]:
    """(``log`` with its angle unwrapped, a note saying so) where it jumps by about a turn between rows and nowhere
    else by more than half one, as an angle wrapped to +-pi (or to [0, 2 pi)) does; else (``log``, None). The
    degrees' check comes first (:func:`check_sensors`)."""
    steps = np.abs(np.diff(log.theta))
    if not (steps > math.pi).any():
        return log, None
    theta = np.unwrap(log.theta)
    if np.max(np.abs(np.diff(theta))) > 0.5 * math.pi:
        return log, None  # not a wrap alone: the sensor jumps, which the fit cuts around
    turns = int((steps > math.pi).sum())
    return log._replace(theta=theta), (f"log {where}: theta wraps at +-pi ({turns} times, as an atan2 encoder gives "
                                       f"it): unwrapped")


def check_sensors(log: RigLog, facts: PlantParams, where: str) -> None:
    """Refuse, in one line, a pole's sensor stuck while the cart moves, and an angle in degrees (a span no pole in rad
    shows unless it spins, and motion the pendulum's physics explains better in degrees)."""
    count = 2 * math.pi / facts.theta_counts if math.isfinite(facts.theta_counts) else 1e-4
    travel = float(np.ptp(log.x))
    if np.ptp(log.theta) <= STUCK_COUNTS * count and travel >= MOVING_CART:
        raise InvalidValue(f"log {where}: theta stays at {log.theta[0]:.4g} rad while the cart travels {travel:.3g} m:"
                           f" the pole's sensor is stuck or not connected")
    if np.max(np.abs(log.theta)) <= 2 * math.pi + 1.0:
        return
    as_rad = regress(log, facts).pole_fit
    as_degrees = regress(log._replace(theta=np.radians(log.theta)), facts).pole_fit
    spinning = as_rad >= 0.5 and as_rad >= as_degrees
    if spinning:
        return
    if as_degrees > as_rad or (np.ptp(log.theta) > 8 * math.pi and np.max(np.abs(log.theta)) > 90):
        raise InvalidValue(f"log {where}: theta spans {np.ptp(log.theta):.4g}, which the pole's motion fits as "
                           f"degrees; invpend takes rad (0 upright, pi hanging)")


def check_senses(log: RigLog, facts: PlantParams, where: str) -> None:
    """Refuse, in one line, a log whose angle counts 0 hanging, or whose x or theta counts against the command's
    sense, as the log's own motion shows it (``log`` zeroed: :func:`~invpend.identify.log.zeroed`; the command's
    sign is what matters, so its unit does not)."""
    r = regress(log, facts)
    gravity, cart, mass = r.sign_of(r.gravity_term), r.sign_of(r.cart_term), r.sign_of(r.cart_mass_term)
    if gravity < 0:
        raise InvalidValue(f"log {where}: the pole moves as if theta counted 0 hanging (it falls away from the angle "
                           f"this log calls pi); invpend counts 0 upright and pi hanging: add pi to theta")
    if mass < 0 and cart < 0:
        raise InvalidValue(f"log {where}: the cart accelerates against the command: x counts the other way (negate x, "
                           f"or the command)")
    if mass < 0:
        raise InvalidValue(f"log {where}: the cart accelerates against the command and the pole follows it: x and "
                           f"theta both count the other way (negate both, or the command)")
    if cart < 0:
        raise InvalidValue(f"log {where}: the pole swings with the cart's acceleration where physics swings it "
                           f"against: theta counts the other way (negate theta; invpend: theta > 0 leans towards +x)")


def check_twice(logs: list[RigLog], paths: list[str]) -> None:
    """Refuse the same log given twice: its held-out end would be fitted."""
    for j in range(len(logs)):
        for i in range(j):
            a, b = logs[i], logs[j]
            if len(a.t) == len(b.t) and all(np.array_equal(p, q) for p, q in zip(a[:4], b[:4], strict=True)):
                raise InvalidValue(f"log {paths[j]} is log {paths[i]} again: give each log once (the last one's "
                                   f"end is held out of the fit)")
