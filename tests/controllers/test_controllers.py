"""The classical controllers: LQR is stable and optimal, PID and energy-LQR pass both experiments."""


import numpy as np
import pytest
import scipy.linalg

from invpend.controllers import LQR, DualLoopPID, EnergySwingUp, lqr_gain
from invpend.controllers.lqr import closed_loop_eigenvalues, lqr_solution
from invpend.envs.task import initial_state
from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import simulate
from invpend.rig.disturbances import scenario
from invpend.rig.plant import linearise


def test_lqr_closed_loop_is_stable(params):
    eig = closed_loop_eigenvalues(params, lqr_gain(params))
    assert np.all(eig.real < 0)


def test_lqr_gain_is_python_controls(params):
    """lqr_solution calls what python-control's lqr calls, to the last bit (python-control is a test dependency)."""
    control = pytest.importorskip("control")
    a, b = linearise(params)
    gain, riccati, _ = control.lqr(a, b, np.diag([1.0, 0.0, 5.0, 0.0]), np.array([[0.05]]))
    ours, our_riccati = lqr_solution(params)
    np.testing.assert_array_equal(ours, np.asarray(gain).ravel())
    np.testing.assert_array_equal(our_riccati, riccati)


def test_the_linearisation_is_jaxs_derivative_of_the_equations():
    """The complex-step linearisation is the automatic derivative of the same equations, to rounding, on plants
    with every term of the equations present."""
    jax = pytest.importorskip("jax")
    from invpend.rig.params import PlantParams
    from invpend.rig.plant import constants, derivatives

    for plant in (PlantParams(), PlantParams(cart_mass=0.7, pole_mass=0.3, pole_half_length=0.21, cart_friction=2.0,
                                             pivot_friction=0.01)):
        for state in ((0.0, 0.0, 0.0, 0.0), (0.1, -0.4, 2.5, 1.3)):
            a, b = linearise(plant, state)
            c = constants(plant)._replace(coulomb_friction=np.float64(0.0))
            with jax.enable_x64(True):
                s0 = jax.numpy.asarray(state)
                a_ad = jax.jacfwd(lambda s, c=c: derivatives(s, 0.0, c))(s0)
                b_ad = jax.jacfwd(lambda u, s0=s0, c=c: derivatives(s0, u, c))(jax.numpy.asarray(0.0))
            np.testing.assert_allclose(a, a_ad, rtol=1e-13, atol=1e-14)
            np.testing.assert_allclose(b.ravel(), b_ad, rtol=1e-13, atol=1e-14)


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


def test_the_sampled_design_minimises_the_continuous_cost_under_a_hold(params):
    """lqrd's gain, the command held over each 20 ms, gives the continuous cost its cost-to-go predicts, lower than the
    continuous design's held alike (the cost integrated over 200 substeps a period); it tends to that design as the
    period shrinks."""
    a, b = linearise(params)
    q, r = np.diag([1.0, 0.0, 5.0, 0.0]), 0.05
    s0, period, substeps = np.array([0.1, 0.0, 0.2, -0.3]), params.control_period, 200
    step = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 5))]]) * period / substeps)

    def held_cost(k):
        s, total = s0.copy(), 0.0
        for _ in range(int(20.0 / period)):
            u = -float(k @ s)
            for _ in range(substeps):  # the trapezoid rule over the period
                nxt = step[:4, :4] @ s + step[:4, 4] * u
                total += 0.5 * (s @ q @ s + nxt @ q @ nxt + 2 * r * u**2) * period / substeps
                s = nxt
        return total

    sampled, riccati = lqr_solution(params, period=period)
    assert held_cost(sampled) == pytest.approx(s0 @ riccati @ s0, rel=1e-4)
    assert held_cost(sampled) < held_cost(lqr_gain(params)) * (1 - 1e-3)
    np.testing.assert_allclose(lqr_gain(params, period=1e-5), lqr_gain(params), rtol=1e-4)


def test_at_a_long_period_only_the_sampled_design_holds(params):
    """At 150 ms a period the continuous design, held, is unstable: lqr and energy-lqr refuse it in one line, and run
    all the same it loses the pole from 0.1 rad; lqrd holds it, and energy-lqrd swings it up and holds it. At 50 ms,
    the longest period of a rig's log, both hold 0.3 rad."""
    from invpend.controllers.lqr import held_spectral_radius
    from invpend.controllers.registry import make_controller
    from invpend.errors import InvalidValue

    rig = params.replace(control_period=0.05)
    for sampled in (False, True):
        assert metrics(simulate(LQR(rig, sampled=sampled), rig, None, (0.0, 0.0, 0.3, 0.0), 10.0))["balanced"]
    slow = params.replace(control_period=0.15)
    for name in ("lqr", "energy-lqr"):
        with pytest.raises(InvalidValue, match="does not hold this plant at a control period of 150 ms.*lqrd"):
            make_controller(name, slow)
    continuous = LQR(params)  # the continuous gain is the same at any period: designed at 20 ms, run at 150
    assert held_spectral_radius(slow, continuous.gain) > 1.0
    assert not metrics(simulate(continuous, slow, None, (0.0, 0.0, 0.1, 0.0), 10.0))["balanced"]
    held = metrics(simulate(LQR(slow, sampled=True), slow, None, (0.0, 0.0, 0.1, 0.0), 10.0))
    assert held["balanced"] and held["max_abs_theta"] < 0.11
    up = metrics(simulate(make_controller("energy-lqrd", slow), slow, None, initial_state("hanging"), 10.0))
    assert up["balanced"] and not up["left_track"]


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
