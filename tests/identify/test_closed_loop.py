"""Closed-loop logs, as labs have them (issue 52), of a rig built in MuJoCo (another engine than the fit's): an LQR
balancing the pole at 1 kHz with a small dither, the command in volts with its gain unknown and the cart weighed;
an energy swing-up at 21 ms in PWM duty. Each is fitted as an open-loop log is: masses and length within 10 %,
the held-out angle error at the check's horizon at most 0.08 rad, the first guess's three times worse."""

import math

import numpy as np
import pytest

from invpend.identify.regression import regress
from invpend.rig.params import PlantParams

pytestmark = pytest.mark.skipif(__import__("importlib").util.find_spec("mujoco") is None,
                                reason="needs the compare extra's mujoco")

LAB = dict(cart_mass=0.94, pole_mass=0.23, pole_half_length=0.33, cart_friction=5.4, coulomb_friction=0.3,
           pivot_friction=0.002, actuator_lag=0.01, track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5,
           force_limit=10.0)
"""A lab's rig (Quanser's IP02 with its long pole, about): nothing of it is the paper's but the rail's encoder."""
VOLTS = 2.0
"""Newtons per volt of the balancing log's amplifier (fitted: the log does not say it)."""
NOISE = (2e-5, 5e-4)
"""The readings' noise beyond the encoders' counts: m, rad."""


def _facts(true: PlantParams, **known) -> PlantParams:
    return PlantParams(track_limit=true.track_limit, theta_counts=true.theta_counts, x_resolution=true.x_resolution,
                       control_period=true.control_period, **known)


def _balancing(period=0.001, dither=0.5, seconds=25.0):
    from invpend.controllers.registry import make_controller
    from invpend.identify.excite import play_closed_loop

    true = PlantParams(**LAB, control_period=period)
    log = play_closed_loop(make_controller("lqrd", true), true, seconds, start=(0.0, 0.0, 0.03, 0.0),
                           dither=dither, obs_noise=NOISE)
    return true, log.scaled(1 / VOLTS)


def _close(fit, true):
    """Masses and length within 10 %, the length identified. (Their intervals are not asked to hold the truth: the
    log is of another engine than the model, MuJoCo's dry friction a constraint that sticks, and the swing-up's cart
    mass came 0.4 % off with an interval of 0.2 %.)"""
    for name in ("cart_mass", "pole_mass", "pole_half_length"):
        if name in fit.values:
            assert fit.values[name] == pytest.approx(getattr(true, name), rel=0.10), name
    assert fit.identified["pole_half_length"]


@pytest.mark.slow
def test_an_lqr_balancing_log_at_1_khz_in_volts_is_identified():
    from invpend.identify.fit import SEGMENT, identify

    true, log = _balancing()
    assert np.ptp(log.theta) < 0.1  # the pole within +-0.05 rad of upright all through
    fit = identify(log, _facts(true, cart_mass=true.cart_mass), known=("cart_mass",), command_gain=None,
                   command_limit=true.force_limit / VOLTS)
    _close(fit, true)
    assert fit.command_gain == pytest.approx(VOLTS, rel=0.05)
    assert fit.segment_seconds < SEGMENT and fit.upright == 1.0
    assert fit.held_out_horizon < 0.8 and any("held-out check predicts" in note for note in fit.notes)
    rms = fit.held_out_rms
    assert rms["theta"] <= 0.08 and rms["theta_prior"] >= 3 * rms["theta"], rms


@pytest.mark.slow
def test_an_energy_swing_up_log_in_duty_is_identified():
    from invpend.controllers.registry import make_controller
    from invpend.identify.excite import play_closed_loop
    from invpend.identify.fit import identify

    true = PlantParams(**LAB, control_period=0.021)
    log = play_closed_loop(make_controller("energy-lqrd", true), true, 25.0, dither=0.3, obs_noise=NOISE)
    assert np.mean(np.cos(log.theta) > 0) > 0.5  # swung up, then held
    duty = log.scaled(1 / true.force_limit)
    fit = identify(duty, _facts(true), command_gain=true.force_limit, command_limit=1.0)
    _close(fit, true)
    assert set(("cart_mass", "pole_mass", "pole_half_length")) <= set(fit.values)
    rms = fit.held_out_rms
    assert rms["theta"] <= 0.08 and rms["theta_prior"] >= 3 * rms["theta"], rms


def test_the_equation_error_estimate_reads_the_length_from_a_balancing_log():
    """No simulation, so no fall: the pole's equivalent length from 10 s of balance within 5 %."""
    true, log = _balancing(seconds=10.0)
    r = regress(log, _facts(true))
    assert 0.75 * r.length == pytest.approx(true.pole_half_length, rel=0.05)


def test_a_command_that_is_the_states_feedback_is_said_to_be():
    """A balancing log with hardly any dither: its command is the state's feedback, which the fit's intervals do not
    allow for; with a dither of its own the command is not."""
    from invpend.identify.fit import FEEDBACK

    true, fed_back = _balancing(dither=0.02, seconds=8.0)
    assert regress(fed_back, _facts(true)).feedback >= FEEDBACK
    true, dithered = _balancing(dither=1.0, seconds=8.0)
    assert regress(dithered, _facts(true)).feedback < FEEDBACK
    assert math.isfinite(regress(dithered, _facts(true)).length)
