import math

import numpy as np
import pytest

from invpend.controllers import OpenLoop
from invpend.evaluation.metrics import balance_start, metrics, recovery_times
from invpend.evaluation.simulate import Trajectory, simulate
from invpend.rig.disturbances import Pulse
from invpend.rig.plant import constants, rollout_jit


def test_open_loop_simulation_matches_rollout(params, rng):
    forces = rng.uniform(-10, 10, 100)
    traj = simulate(OpenLoop(forces), params, None, (0, 0, math.pi, 0), 2.0)
    ref = np.asarray(rollout_jit(np.array([0, 0, math.pi, 0.0]), forces, np.zeros(100), constants(params), substeps=10))
    np.testing.assert_allclose(traj.states[1:], ref, atol=1e-12)
    assert traj.states.shape == (101, 4) and np.isnan(traj.force[-1])
    np.testing.assert_allclose(traj.force[:-1], forces)


def test_balance_start():
    th = np.array([3.0, 1.0, 0.1, 0.3, 0.1, 0.05, 0.0])
    assert balance_start(th) == 4
    assert balance_start(np.array([0.0, 0.1])) == 0
    assert balance_start(np.array([0.0, 0.3])) is None


def test_recovery_time_definition():
    t = np.arange(0, 4, 0.02)
    theta = np.zeros_like(t)
    # a pulse at t = 1 causes a deviation decaying to below 2 % of its peak at t = 2
    k1 = int(round(1 / 0.02))
    theta[k1:k1 + 50] = 0.05 * np.linspace(1, 0, 50)
    rec = recovery_times(t, theta, np.array([1.0, 3.0]), 0.0)
    # band = max(2 % of 0.05, 1e-3) = 1e-3; the ramp 0.05 (1 - j/49) is last above it at j = 48,
    # so theta stays inside from j = 49 on: 49 samples of 20 ms after the onset.
    assert rec[0] == pytest.approx(0.98)
    assert rec[1] == 0.0
    theta[-1] = 0.01  # not settled at the end of the last window
    assert math.isnan(recovery_times(t, theta, np.array([1.0, 3.0]), 0.0)[1])


def test_metrics_recomputed_from_csv(tmp_path, params):
    from invpend.controllers import DualLoopPID

    traj = simulate(DualLoopPID(), params, Pulse(), (0, 0, 0, 0), 10.0)
    path = tmp_path / "t.csv"
    traj.save_csv(path)
    again = Trajectory.load_csv(path, onsets=Pulse().onsets(10.0))
    a, b = metrics(traj), metrics(again)
    for key in ("max_abs_x_dot", "max_abs_theta", "max_abs_theta_dot", "max_abs_x", "rms_force"):
        assert a[key] == pytest.approx(b[key], rel=1e-8)
    assert len(a["recovery_times"]) == 3


def _pulse_signal(decay, level=0.0, noise=0.0, seed=0):
    """theta at 20 ms: quiet (at ``level``, plus noise) until a pulse at 1 s, then ``decay(dt)`` on top."""
    t = np.round(np.arange(0, 3, 0.02), 10)
    rng = np.random.default_rng(seed)
    after = np.clip(t - 1.0, 0, None)
    theta = level + np.where(t >= 1.0, decay(after), 0.0) + noise * rng.standard_normal(len(t))
    return t, theta


def test_residual_recovery_of_an_exponential_decay():
    from invpend.evaluation.metrics import residual_recovery_times

    tau = 0.3
    t, theta = _pulse_signal(lambda d: 0.05 * np.exp(-d / tau))
    (rec,) = residual_recovery_times(t, theta, np.array([1.0]), 0.0)
    # inside the 10 % band once exp(-d/tau) <= 0.1, i.e. d >= tau ln 10 = 0.691 s: the first sample is 0.70 s
    assert rec == pytest.approx(0.70, abs=1e-9)


def test_residual_recovery_of_a_damped_oscillation():
    from invpend.evaluation.metrics import residual_recovery_times

    tau = 0.25
    t, theta = _pulse_signal(lambda d: 0.04 * np.exp(-d / tau) * np.cos(2 * np.pi * 2.0 * d))
    (rec,) = residual_recovery_times(t, theta, np.array([1.0]), 0.0)
    bound = tau * np.log(10)  # the envelope is inside the band from here on
    assert bound - 0.25 <= rec <= bound + 0.02  # the last excursion outside is within a half period before it


def test_residual_recovery_is_relative_to_the_level_before_the_pulse():
    from invpend.evaluation.metrics import recovery_times, residual_recovery_times

    t, theta = _pulse_signal(lambda d: 0.03 * np.exp(-d / 0.2), level=0.05)
    (rec,) = residual_recovery_times(t, theta, np.array([1.0]), 0.0)
    assert rec == pytest.approx(0.48, abs=1e-9)  # 0.2 ln 10 = 0.46 -> 0.48
    assert math.isnan(recovery_times(t, theta, np.array([1.0]), 0.0)[0])  # |theta| itself never gets small


def test_residual_recovery_with_noise_uses_the_residual_band():
    from invpend.evaluation.metrics import residual_recovery_times

    t, theta = _pulse_signal(lambda d: 0.05 * np.exp(-d / 0.2), noise=0.002)
    (rec,) = residual_recovery_times(t, theta, np.array([1.0]), 0.0)
    assert math.isfinite(rec) and 0.3 < rec < 0.8  # the band is 3 x the noise's RMS, not swamped by it


def test_a_pulse_that_does_not_settle_is_censored(params):
    from invpend.evaluation.metrics import residual_recovery_times

    t, theta = _pulse_signal(lambda d: 0.02 * np.cos(2 * np.pi * d))  # undamped
    assert math.isnan(residual_recovery_times(t, theta, np.array([1.0]), 0.0)[0])
    from invpend.controllers import LQR

    m = metrics(simulate(LQR(params), params, Pulse(), (0, 0, 0, 0), 11.0))
    assert m["recovery_pulses"] == 3 and m["recovery_settled"] == sum(np.isfinite(m["recovery_times"]))
    assert m["recovery_settled"] >= 2 and 1.0 < m["recovery_time"] < 2.0
