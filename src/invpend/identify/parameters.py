"""The names of what ``invpend identify`` fits, and the rule on what must be known to fit them: light to import (no
JAX), so that the command line checks its arguments before the fit's stack loads (:mod:`invpend.identify.fit`)."""

from __future__ import annotations

import math

from invpend.errors import InvalidValue

__all__ = ["FITTED", "OF_THE_LOG", "PARAMETERS", "check_gain_or_mass", "gain_and_limit"]

FITTED = ("cart_mass", "pole_mass", "pole_half_length", "cart_friction", "coulomb_friction", "pivot_friction",
          "actuator_lag", "force_deadband", "coulomb_speed")
"""The plant's parameters fitted; every other one is a fact (given with ``--set``, else the paper's)."""
OF_THE_LOG = ("command_gain", "force_offset", "reading_delay")
"""The log's own numbers fitted beside them: the newtons per unit of its command (held where given as a fact), a
constant force on the cart in N (an amplifier's offset, a tilted track), and the delay in s between a command's row
and its acting on the cart as the readings see it (a sensor read late, a command sent late: from the log alone the
two are one latency), from none to :data:`HISTORY` of the fit's steps (:func:`problem_period`)."""
PARAMETERS = FITTED + OF_THE_LOG


def check_gain_or_mass(command_gain: float | None, known) -> None:
    """:class:`~invpend.errors.InvalidValue` unless the command's gain is a fact or a mass is (``known`` holds
    ``cart_mass`` or ``pole_mass``): the motion alone scales the gain and the masses together."""
    if command_gain is None and not {"cart_mass", "pole_mass"} & set(known):
        raise InvalidValue("the motion alone cannot separate its gain from the masses: give the command's gain "
                           "(newtons per unit; --command-gain) or a weighed mass as a fact (--set pole_mass=KG)")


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
