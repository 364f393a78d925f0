"""The names of what ``invpend identify`` fits, and the rule on what must be known to fit them: light to import (no
JAX), so that the command line checks its arguments before the fit's stack loads (:mod:`invpend.identify.fit`)."""

from __future__ import annotations

from invpend.errors import InvalidValue

__all__ = ["FITTED", "OF_THE_LOG", "PARAMETERS", "check_gain_or_mass"]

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
