"""The supervisor's limits, reading by reading and command by command."""

import math

import numpy as np
import pytest

from invpend.deploy.protocol import FLAGS, Reading
from invpend.deploy.supervisor import Supervisor
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import CommandScale

RIG = PlantParams(track_limit=0.2, force_limit=4.5, cart_mass=0.4, pole_mass=0.09)


def test_a_command_is_saturated_and_sent_in_the_rigs_unit():
    sup = Supervisor(RIG, CommandScale("duty", 4.5))
    assert sup.command(100.0, np.zeros(4)) == (1.0, False)
    assert sup.command(-2.25, np.zeros(4)) == (-0.5, False)
    assert sup.command(math.nan, np.zeros(4)) == (0.0, False)


def test_the_software_limit_brakes_a_cart_that_could_not_stop_before_the_end():
    sup = Supervisor(RIG, CommandScale("duty", 4.5))
    value, limited = sup.command(4.5, np.array([0.15, 0.6, 0.0, 0.0]))  # 5 cm from the end at 0.6 m/s, pushed on
    assert limited and value == -1.0
    assert sup.command(4.5, np.array([0.15, -0.5, 0.0, 0.0])) == (1.0, False)  # moving inward: left alone
    unguarded = Supervisor(RIG, CommandScale("duty", 4.5), guarded=False)
    assert unguarded.command(4.5, np.array([0.15, 0.6, 0.0, 0.0])) == (1.0, False)


@pytest.mark.parametrize(("flags", "x", "theta", "reason"), [
    (0, 0.0, math.nan, "not a number"), (FLAGS["fault"], 0.0, 3.0, "a fault"),
    (FLAGS["watchdog"], 0.0, 3.0, "watchdog"), (FLAGS["end_low"], -0.2, 3.0, "negative end switch"),
    (FLAGS["end_high"], 0.2, 3.0, "positive end switch"), (0, 0.25, 3.0, "left the rail"),
    (FLAGS["enabled"], 0.1, 3.0, None),
])
def test_every_reason_to_stop_is_named(flags, x, theta, reason):
    verdict = Supervisor(RIG, CommandScale()).verdict(Reading(0, 0, 0, 0, flags), x, theta)
    assert verdict is None if reason is None else reason in verdict
