"""The names of what ``invpend identify`` fits, and the rule on what must be known to fit them: light to import (no
JAX), so that the command line checks its arguments before the fit's stack loads (:mod:`invpend.identify.fit`)."""

from __future__ import annotations

import math
from typing import NamedTuple

from invpend.errors import InvalidValue
from invpend.rig.params import PlantParams

__all__ = ["FITTED", "OF_THE_LOG", "PARAMETERS", "ROWS", "TABLE", "Fitted", "check_gain_or_mass", "gain_and_limit"]

FORCE = "force"
"""A bound given as a share of the rig's force limit."""
DELAY = "delay"
"""The reading delay's upper bound: the periods of command a segment keeps before it (``fit.HISTORY``)."""


class Fitted(NamedTuple):
    """One parameter the fit finds: a row of :data:`TABLE`."""

    name: str
    unit: str
    scale: float
    """Its typical size: the optimiser works on the parameter divided by it."""
    lower: float
    """The fit's lower bound (times the force limit where :attr:`bounds_in` is :data:`FORCE`)."""
    upper: float
    """The fit's upper bound (the same; ignored for the reading delay, :data:`DELAY`)."""
    identified_within: tuple[str, float]
    """("relative" or "absolute", size): the largest 95 % half-width at which it counts as identified."""
    fixed_by: str
    """How a user makes it a fact, not fitted."""
    bounds_in: str = ""
    """"" (the bounds as they stand), :data:`FORCE` or :data:`DELAY`."""
    physical_zero: bool = False
    """Its lower bound, zero, is the physics' own (no friction), not the fit's: a value there is identified."""
    of_the_log: bool = False
    """A number of the log's (its command's gain, an offset, a delay), not of the plant's :class:`PlantParams`."""


TABLE = (
    Fitted("cart_mass", "kg", 0.5, 0.01, 50.0, ("relative", 0.10), "--set cart_mass=KG"),
    Fitted("pole_mass", "kg", 0.1, 0.005, 20.0, ("relative", 0.10), "--set pole_mass=KG"),
    Fitted("pole_half_length", "m", 0.25, 0.02, 3.0, ("relative", 0.10), "--set pole_half_length=M"),
    Fitted("cart_friction", "N*s/m", 0.5, 0.0, 50.0, ("absolute", 0.2), "--set cart_friction=N*S/M",
           physical_zero=True),
    Fitted("coulomb_friction", "N", 0.5, 0.0, 0.5, ("absolute", 0.1), "--set coulomb_friction=N", FORCE, True),
    Fitted("pivot_friction", "N*m*s", 0.002, 0.0, 1.0, ("absolute", 1e-3), "--set pivot_friction=N*M*S",
           physical_zero=True),
    Fitted("actuator_lag", "s", 0.02, 0.0, 0.5, ("absolute", 0.01), "--set actuator_lag=S", physical_zero=True),
    Fitted("force_deadband", "N", 0.5, 0.0, 0.5, ("absolute", 0.15), "--set force_deadband=N", FORCE, True),
    # the dry friction's speed stops at 1 mm/s, where MuJoCo's rails, which stick, fit
    Fitted("coulomb_speed", "m/s", 0.01, 0.001, 0.05, ("absolute", 0.005), "--set coulomb_speed=M/S"),
    Fitted("command_gain", "N per unit", 1.0, 1e-3, 1e4, ("relative", 0.05), "--command-gain N_PER_UNIT",
           of_the_log=True),
    Fitted("force_offset", "N", 0.1, -0.5, 0.5, ("absolute", 0.1), "always fitted", FORCE, of_the_log=True),
    Fitted("reading_delay", "s", 0.01, 0.0, math.inf, ("absolute", 0.003), "always fitted", DELAY,
           of_the_log=True),
)
"""Every parameter the fit finds, one row each: adding a parameter is adding a row and its place in the model
(``docs/architecture.md``, "Adding a fitted parameter"). The identified sizes: 10 % of the value for the masses and
the length (the goal's accuracy), and for the rest an absolute size below which its error hardly moves a
controller."""
FITTED = tuple(row.name for row in TABLE if not row.of_the_log)
"""The plant's parameters fitted; every other one is a fact (given with ``--set``, else the paper's)."""
OF_THE_LOG = tuple(row.name for row in TABLE if row.of_the_log)
"""The log's own numbers fitted beside them: the newtons per unit of its command (held where given as a fact), a
constant force on the cart in N (an amplifier's offset, a tilted track), and the delay in s between a command's row
and its acting on the cart as the readings see it (a sensor read late, a command sent late: from the log alone the
two are one latency), from none to ``fit.HISTORY`` of the fit's steps (``fit.problem_period``)."""
PARAMETERS = FITTED + OF_THE_LOG
"""The fit's vector, in order: the plant's parameters, then the log's."""
ROWS = {row.name: row for row in TABLE}
""":data:`TABLE`'s rows by name."""


def check_gain_or_mass(command_gain: float | None, known) -> None:
    """:class:`~invpend.errors.InvalidValue` unless the command's gain is a fact or a mass is (``known`` holds
    ``cart_mass`` or ``pole_mass``): the motion alone scales the gain and the masses together."""
    if command_gain is None and not {"cart_mass", "pole_mass"} & set(known):
        raise InvalidValue("the motion alone cannot separate its gain from the masses: give the command's gain "
                           "(newtons per unit; --command-gain) or a weighed mass as a fact (--set pole_mass=KG)")


def with_command_limit(plant: PlantParams, gain: float, limit: float | None) -> PlantParams:
    """``plant`` with its force limit the command's ``limit`` (in its unit) times its ``gain``, where a limit is
    given (:func:`gain_and_limit`)."""
    return plant if limit is None else plant.replace(force_limit=gain * limit)


def gain_and_limit(unit: str, gain: float | None, limit: float | None, force_limit: float,
                   force_limit_known: bool) -> tuple[float | None, float | None]:
    """(newtons per unit of a log's command, None to fit it; the command's limit in its ``unit``, None where the
    force limit in N is the fact), from the command's ``gain`` and ``limit`` as given (None where not) and the
    plant's ``force_limit`` (a fact where ``force_limit_known``), checked against each other: a command in newtons
    has a gain of 1; a duty's limit is 1 (its full scale) unless a limit is given; a limit given in both units is
    the gain, and a force limit beyond what full duty gives is a contradiction."""
    if gain is not None and not (math.isfinite(gain) and gain > 0):
        raise InvalidValue(f"--command-gain must be a positive number (N per unit of the command), got {gain:g}")
    if unit == "N":
        if gain is not None and gain != 1.0:
            raise InvalidValue(f"--command-gain {gain:g}: a command in newtons has a gain of 1 N per N; a command "
                               f"in volts or PWM duty needs --command-unit V or duty")
        gain = 1.0
    if limit is None and unit == "duty" and not force_limit_known:
        limit = 1.0  # a PWM duty's full scale, unless the force limit is given in N
    if limit is None:
        if unit == "duty" and gain is not None and force_limit > gain * (1 + 1e-6):
            raise InvalidValue(f"force_limit={force_limit:g} N is more than full duty gives (--command-gain "
                               f"{gain:g} N per unit): lower the force limit or correct the gain")
        return gain, None
    if not (math.isfinite(limit) and limit > 0):
        raise InvalidValue(f"--command-limit must be a positive number (in the command's unit), got {limit:g}")
    if not force_limit_known:
        return gain, limit
    implied = force_limit / limit
    if gain is None:
        return implied, None
    if not math.isclose(gain, implied, rel_tol=1e-6):
        raise InvalidValue(f"force_limit={force_limit:g} (N) and --command-limit {limit:g} ({unit}) give "
                           f"{implied:g} N per unit, not the command's gain {gain:g}")
    return gain, None
