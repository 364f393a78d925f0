import math

import numpy as np
import pytest

from invpend.controllers import OpenLoop
from invpend.disturbances import Pulse
from invpend.evaluation import Trajectory, balance_start, metrics, recovery_times, simulate
from invpend.plant import constants, rollout_jit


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
