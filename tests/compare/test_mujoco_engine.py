"""invpend's plant against MuJoCo, an engine that is not this project's: the open loop agrees to rounding,
and each effect of a real rig, alone and together, gives the closed loop the same outcome in both."""

import math

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the 'compare' extra is not installed")

from invpend.controllers.registry import make_controller  # noqa: E402
from invpend.envs.task import behavioural_success, initial_state  # noqa: E402
from invpend.evaluation import mujoco_engine  # noqa: E402
from invpend.evaluation.metrics import metrics  # noqa: E402
from invpend.evaluation.simulate import simulate  # noqa: E402
from invpend.rig import scalar
from invpend.rig.disturbances import scenario  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402

pytestmark = pytest.mark.compare


@pytest.mark.parametrize("motor", [{}, {"motor_torque_constant": 7.68e-3, "motor_voltage_limit": 6.0}])
def test_the_open_loop_agrees_with_mujoco_to_rounding(motor):
    """2 s of random forces from near hanging, both integrators at 0.5 ms: the same trajectory to 1e-9; with the
    IP02's DC motor too (its back-EMF, its voltage limit below the force limit), which MuJoCo models on its own."""
    p = PlantParams(substeps=40, pivot_friction=0.005, cart_friction=0.3, **motor)
    forces = np.random.default_rng(0).uniform(-15, 15, 100)
    s0 = [0.0, 0.0, math.pi - 0.3, 0.0]
    engine = mujoco_engine.MujocoCartPole(p, timestep=5e-4)
    engine.reset(s0)
    c, s = scalar.constants(p), np.array(s0)
    worst = 0.0
    for f in forces:
        s, _ = scalar.step(s, f, 0.0, c, p.substeps)
        worst = max(worst, float(np.max(np.abs(s - engine.step(f)))))
    assert worst < 1e-9, worst


@pytest.mark.slow
@pytest.mark.parametrize("effect", [{"actuator_lag": 0.03}, {"coulomb_friction": 0.5}, {"force_deadband": 0.5},
                                    {"theta_counts": 2048, "x_resolution": 5e-5}])
def test_each_effect_holds_the_same_in_both_engines(effect):
    """LQR from tilted under the pulse train: held in both, settled max |theta| within 3 % (dry friction is
    MuJoCo's own model, with stiction: the one that differs most, 0.5 % measured)."""
    p = PlantParams(**effect)
    runs = [run(make_controller("lqr"), p, scenario("pulse"), initial_state("tilted"), 10.0)
            for run in (simulate, mujoco_engine.simulate)]
    assert all(bool(behavioural_success(r.states)) for r in runs)
    ours, theirs = (metrics(r)["settled_max_abs_theta"] for r in runs)
    assert theirs == pytest.approx(ours, rel=0.03)


@pytest.mark.slow
def test_all_effects_together_lose_energy_lqr_in_both_engines_and_not_lqr():
    rig = PlantParams(actuator_lag=0.03, coulomb_friction=0.5, force_deadband=0.5, theta_counts=2048,
                      x_resolution=5e-5, pivot_friction=0.002)
    for controller, start, held in (("lqr", "tilted", True), ("energy-lqr", "hanging", False)):
        for run in (simulate, mujoco_engine.simulate):
            traj = run(make_controller(controller), rig, scenario("pulse"), initial_state(start), 10.0)
            assert bool(behavioural_success(traj.states)) == held, (controller, run.__module__)
