"""The classical controllers: LQR is stable and optimal, PID and energy-LQR pass both experiments."""


import numpy as np
import pytest
import scipy.linalg

from invpend.controllers import LQR, DualLoopPID, EnergySwingUp, lqr_gain
from invpend.controllers.lqr import closed_loop_eigenvalues
from invpend.envs.task import initial_state
from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import simulate
from invpend.rig.disturbances import scenario
from invpend.rig.plant import linearise


def test_lqr_closed_loop_is_stable(params):
    eig = closed_loop_eigenvalues(params, lqr_gain(params))
    assert np.all(eig.real < 0)


def test_lqr_gain_matches_riccati_from_scipy(params):
    a, b = linearise(params)
    q, r = np.diag([1.0, 0.0, 5.0, 0.0]), np.array([[0.05]])
    p = scipy.linalg.solve_continuous_are(a, b, q, r)
    np.testing.assert_allclose(lqr_gain(params), (b.T @ p / 0.05).ravel(), rtol=1e-6)


def test_lqr_is_optimal_against_perturbed_gains(params):
    """The LQR gain gives the lowest quadratic cost from a small tilt among nearby gains."""
    a, b = linearise(params)
    q, r = np.diag([1.0, 0.0, 5.0, 0.0]), 0.05
    s0 = np.array([0.0, 0.0, 0.05, 0.0])

    def cost(k):
        acl = a - b @ k.reshape(1, 4)
        if np.max(np.linalg.eigvals(acl).real) >= 0:
            return np.inf
        p = scipy.linalg.solve_continuous_lyapunov(acl.T, -(q + r * np.outer(k, k)))
        return s0 @ p @ s0

    k = lqr_gain(params)
    best = cost(k)
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert cost(k * (1 + 0.05 * rng.standard_normal(4))) >= best - 1e-12


@pytest.mark.parametrize("experiment", ["white-noise", "pulse"])
def test_pid_from_upright_holds_the_pole(params, experiment):
    m = metrics(simulate(DualLoopPID(), params, scenario(experiment), initial_state("upright"), 10.0))
    assert m["balanced"] and m["swing_up_time"] == 0.0
    assert m["max_abs_theta"] < 0.04  # a reference simulation held |theta| under 0.04 rad in white noise
    assert m["max_abs_x"] < 0.5


@pytest.mark.parametrize("experiment", ["white-noise", "pulse"])
def test_energy_lqr_swings_up_from_hanging_and_holds(params, experiment):
    m = metrics(simulate(EnergySwingUp(params), params, scenario(experiment), initial_state("hanging"), 10.0))
    assert m["balanced"] and not m["left_track"]
    assert m["swing_up_time"] < 3.0
    assert m["max_abs_x"] < 1.5


@pytest.mark.parametrize("experiment", ["white-noise", "pulse"])
def test_lqr_from_upright_holds(params, experiment):
    m = metrics(simulate(LQR(params), params, scenario(experiment), initial_state("upright"), 10.0))
    assert m["balanced"] and m["max_abs_theta"] < 0.2


def test_pid_integrates_and_resets():
    pid = DualLoopPID()
    state = np.array([0.1, 0.0, 0.0, 0.0])
    first = pid(0.0, state)
    second = pid(0.02, state)
    assert first == pytest.approx(1.6) and second == pytest.approx(1.6 + 5 * 0.1 * 0.02)
    pid.reset()
    assert pid(0.0, state) == pytest.approx(first)
    assert pid(0.0, np.array([0.0, 0.0, 1.0, 0.0])) == 15.0  # saturated


def test_energy_controller_inverts_the_cart_dynamics(params):
    """The force it computes for a commanded acceleration really produces that acceleration."""
    from invpend.rig.plant import constants, derivatives

    ctl = EnergySwingUp(params)
    c = constants(params)
    for state in ([0.1, 0.5, 2.0, 1.0], [0.0, -1.0, -0.5, 3.0]):
        u = ctl.force_for_acceleration(np.array(state), 4.0)
        assert float(derivatives(np.array(state), u, c)[1]) == pytest.approx(4.0)


def test_energy_lqr_on_a_heavier_plant(params):
    p = params.replace(cart_mass=0.8, pole_mass=0.25)
    m = metrics(simulate(EnergySwingUp(p), p, scenario("none"), initial_state("hanging"), 10.0))
    assert m["balanced"]
