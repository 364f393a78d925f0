"""invpend robustness: the batched closed loop is the step-by-step one, grids parse, bad input is exit 2."""

import csv

import jax
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.cli import main
from invpend.controllers.policy import load_policy, save_policy
from invpend.controllers.registry import make_controller
from invpend.envs.task import initial_state
from invpend.evaluation.robustness import batched_closed_loop, parse_axis, robustness_map
from invpend.evaluation.simulate import simulate
from invpend.rig.disturbances import scenario
from invpend.rig.params import PlantParams
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry


@pytest.mark.parametrize("name,start", [("pid", "upright"), ("lqr", "upright"), ("energy-lqr", "hanging")])
def test_batched_closed_loop_is_the_step_by_step_one(name, start):
    nominal = PlantParams()
    heavier = nominal.replace(pole_mass=0.3, cart_friction=0.2)
    dist = scenario("pulse").forces(500, 0.02)
    states = batched_closed_loop(make_controller(name), [{}, {"pole_mass": 0.3, "cart_friction": 0.2}], dist,
                                 initial_state(start))
    for i, plant in enumerate((nominal, heavier)):
        ref = simulate(make_controller(name), plant, scenario("pulse"), initial_state(start), 10.0).states
        np.testing.assert_allclose(states[i], ref, atol=1e-8)


def test_a_policy_runs_batched_like_the_numpy_controller(tmp_path):
    cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"), seed=3)
    save_policy(tmp_path, "ddpg", 15.0, jax.device_get(init_carry(cfg).agent.actor))
    policy = load_policy(tmp_path)
    states = batched_closed_loop(policy, [{}], np.zeros(100), initial_state("hanging"))
    ref = simulate(policy, duration=2.0).states
    np.testing.assert_allclose(states[0], ref, atol=1e-4)


def test_delay_and_noise_degrade_the_loop():
    lqr = make_controller("lqr")
    dist = scenario("pulse").forces(500, 0.02)
    points = [{}, {"action_delay": 3.0}, {"obs_noise": 0.02}]
    states = batched_closed_loop(lqr, points, dist, initial_state("upright"))
    worst = np.abs(states[:, 250:, 2]).max(axis=1)
    assert worst[1] > worst[0] and worst[2] > worst[0]
    again = batched_closed_loop(lqr, points, dist, initial_state("upright"))
    np.testing.assert_array_equal(states, again)  # noise is seeded


def test_the_effects_of_real_rigs_degrade_the_loop():
    """The actuator's lag and dead zone and the cart's dry friction act in the maps: LQR's settled swing grows
    with the lag, and each effect at its largest here loses the pole."""
    for axis in ("actuator_lag=0:0.1:5", "force_deadband=0:4:3", "coulomb_friction=0:3:3"):
        m = robustness_map("lqr", [parse_axis(axis)])
        held, swing = m.results["held"], m.results["settled_max_abs_theta"]
        assert held[0] and not held[-1], axis
        assert np.all(np.diff(swing[held]) > 0), axis


def test_axes_parse_scaled_and_absolute():
    assert parse_axis("pole_mass=0.1:0.4:4").values == pytest.approx((0.1, 0.2, 0.3, 0.4))
    assert parse_axis("pole_mass=0.5x:2x:2").values == pytest.approx((0.1, 0.4))
    assert parse_axis("action_delay=0:3:4").values == (0.0, 1.0, 2.0, 3.0)
    m = robustness_map("lqr", [parse_axis("force_limit=4:15:3")])
    assert m.results["held"].tolist() == [True, True, True] and (m.initial, m.scenario) == ("tilted", "pulse")


def test_a_map_excites_its_controller_and_an_absurd_plant_is_not_held():
    """Started exactly upright with no disturbance nothing moves, and every plant looks held; the map's default
    (tilted start, pulse train) tells the nominal plant from one with a pole 20 times heavier and 8 times longer."""
    axes = [parse_axis("pole_mass=1x:20x:2"), parse_axis("pole_half_length=1x:8x:2")]
    idle = robustness_map("pid", axes, "none", "upright")
    assert idle.results["held"].all() and np.nanmax(idle.results["settled_max_abs_theta"]) == 0.0
    for controller in ("pid", "lqr"):
        m = robustness_map(controller, axes)
        held = dict(zip([(p["pole_mass"], p["pole_half_length"]) for p in m.points], m.results["held"], strict=True))
        assert held[min(held)] and not held[max(held)], controller


@pytest.mark.parametrize("grid,needle", [
    ("wheel_size=1:2:3", "unknown variable"),
    ("pole_mass=0.4:0.1:3", "LO must be below HI"),
    ("pole_mass=0.1:0.4:1", "N must be from 2 to 101"),
    ("pole_mass=-1:0.4:3", "pole_mass"),
    ("action_delay=0:5:3", "within 0 to 3"),
    ("obs_noise=0.5x:1:3", "only a plant parameter"),
    ("pole_mass", "NAME=LO:HI:N"),
    ("actuator_lag=-0.01:0.05:3", "actuator_lag must not be negative"),
    ("force_deadband=0:20:3", "below force_limit"),
])
def test_bad_grids_are_exit_2(tmp_path, capsys, grid, needle):
    assert main(["robustness", "--controller", "lqr", "--grid", grid, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_cli_writes_maps_csv_and_the_held_fraction(tmp_path, capsys):
    code = main(["robustness", "--controller", "lqr", "--controller", "energy-lqr", "--grid", "pole_mass=0.5x:2x:3",
                 "--grid", "action_delay=0:2:3", "--out", str(tmp_path)])
    assert code == 0 and "fraction of the grid held" in capsys.readouterr().out
    with open(tmp_path / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 9 and {r["controller"] for r in rows} == {"lqr", "energy-lqr"}
    assert {(r["initial"], r["scenario"]) for r in rows} == {("tilted", "pulse"), ("hanging", "pulse")}
    assert len(list(tmp_path.glob("map-*.png"))) == 2
