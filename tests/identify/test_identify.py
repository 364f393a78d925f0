"""A controller for a rig from its data: the log, the excitation, the grey-box fit, the rig file, the rail-aware
swing-up, and the whole way from an unknown rig to a controller that holds it, in invpend and in MuJoCo."""

import math

import numpy as np
import pytest

from invpend.cli import main
from invpend.errors import ConfigError, InvalidValue
from invpend.identify.excite import IDENTIFIED_VARIANTS, VARIANTS, _open_loop, _scaled, excitation, play
from invpend.identify.log import RigLog, read_log, write_log
from invpend.rig.params import CONTROL_PERIOD, PlantParams
from invpend.rig.rigfile import RigFile, load_rig, randomisation, write_rig

FACTS = {"track_limit": 0.4, "theta_counts": 4096.0, "x_resolution": 2e-5}
"""What a user knows of a rig of 0.8 m: its rail and its encoders."""
GUESS = PlantParams(**FACTS)
"""The first guess: the paper's cart-pole on that rail with those encoders."""

RIGS = {
    "heavy-cart": dict(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5, coulomb_friction=0.3,
                       pivot_friction=0.002, actuator_lag=0.02, force_deadband=0.4, **FACTS),
    "long-pole": dict(cart_mass=0.35, pole_mass=0.3, pole_half_length=0.45, cart_friction=0.4, coulomb_friction=0.15,
                      pivot_friction=0.001, actuator_lag=0.03, force_deadband=0.2, track_limit=0.6,
                      theta_counts=2048.0, x_resolution=5e-5),
    "light": dict(cart_mass=0.55, pole_mass=0.08, pole_half_length=0.18, cart_friction=3.0, coulomb_friction=0.5,
                  coulomb_speed=0.003, pivot_friction=0.0005, actuator_lag=0.01, force_deadband=0.6, track_limit=0.5,
                  theta_counts=4096.0, x_resolution=2e-5),
}
"""Rigs drawn away from the paper's (masses, length and frictions off by factors of 0.4 to 40, rails of 0.8 to
1.2 m; the light one's dry friction three times as sharp as the first guess's), held out from the design of the
signal and the fit: the fit sees only their logs and their facts."""


def _facts(true: PlantParams) -> PlantParams:
    return PlantParams(track_limit=true.track_limit, theta_counts=true.theta_counts, x_resolution=true.x_resolution)


def _write(path, t, command, x, theta):
    with open(path, "w") as f:
        f.write("t,command,x,theta\n")
        for row in zip(t, command, x, theta, strict=True):
            f.write(",".join(f"{v:.6g}" for v in row) + "\n")


def _log(seconds=6.0):
    t = np.arange(int(seconds / CONTROL_PERIOD)) * CONTROL_PERIOD
    return t, np.sin(t), np.zeros_like(t), np.full_like(t, math.pi)


@pytest.mark.parametrize("change, message", [
    (lambda t, u, x, th: (t * 100, u, x, th), "2 s apart"),
    (lambda t, u, x, th: (np.delete(t, 50), np.delete(u, 50), np.delete(x, 50), np.delete(th, 50)), "1 rows missing"),
    (lambda t, u, x, th: (t[:100], u[:100], x[:100], th[:100]), "at least 5 s"),
])
def test_a_log_of_another_period_with_gaps_or_too_short_is_refused_in_one_line(tmp_path, capsys, change, message):
    path = tmp_path / "log.csv"
    _write(path, *change(*_log()))
    with pytest.raises(InvalidValue, match=message):
        read_log(path)
    assert main(["identify", str(path), "--out", str(tmp_path / "rig.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message.split()[0] in err
    assert not (tmp_path / "rig.toml").exists()


def test_a_log_without_its_header_or_with_a_word_in_it_is_refused(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("time,u,x,theta\n0,0,0,3.14\n")
    with pytest.raises(InvalidValue, match="header t,command,x,theta"):
        read_log(path)
    path.write_text("t,command,x,theta\n0,zero,0,3.14\n")
    with pytest.raises(InvalidValue, match="line 2"):
        read_log(path)


def test_a_log_is_read_as_it_was_written(tmp_path):
    log = RigLog(*(np.asarray(c) for c in _log()))
    write_log(tmp_path / "log.csv", log)
    again = read_log(tmp_path / "log.csv")
    for a, b in zip(log[:4], again[:4], strict=True):
        np.testing.assert_allclose(a, b, atol=1e-8)


@pytest.mark.slow
@pytest.mark.parametrize("variants", [VARIANTS, IDENTIFIED_VARIANTS])
def test_the_excitation_keeps_the_cart_inside_the_margin_on_every_variant(float64, variants):
    import jax.numpy as jnp

    margin = 0.25
    command = excitation(GUESS, 20.0, margin, variants=variants)
    assert 0.05 * GUESS.force_limit <= np.max(np.abs(command)) <= 0.8 * GUESS.force_limit
    for factors in variants:
        states = _open_loop(jnp.asarray(command), _rig(_scaled(GUESS, factors)), jnp.asarray([0, 0, math.pi, 0.0]),
                            GUESS)
        assert np.max(np.abs(np.asarray(states)[:, 0])) <= (1 - margin) * GUESS.track_limit + 1e-9
    # rich: large and small commands, and a quiet end in which the pole swings freely
    moving = np.abs(command[: int(0.8 * len(command))])
    assert np.mean(moving < 0.2 * np.max(moving)) > 0.1 and np.mean(moving > 0.6 * np.max(moving)) > 0.05
    assert np.all(command[-int(0.1 * len(command)):] == 0)


def _rig(plant):
    from invpend.rig.variation import fixed

    return fixed({}, plant)


def test_an_excitation_the_rail_cannot_hold_is_refused():
    with pytest.raises(InvalidValue, match="no excitation of useful amplitude"):
        excitation(GUESS.replace(track_limit=0.01), 20.0)


def test_a_rig_file_holds_its_values_intervals_and_facts(tmp_path):
    plant = PlantParams(cart_mass=0.8, track_limit=0.4, theta_counts=4096.0)
    rig = RigFile(plant, {"cart_mass": (0.78, 0.82)}, {"cart_mass": True, "pole_mass": False},
                  ("track_limit", "theta_counts"), {"log": "log.csv"})
    write_rig(tmp_path / "rig.toml", rig)
    assert load_rig(tmp_path / "rig.toml") == rig
    assert randomisation(rig, spread=0.05) == ("cart_mass=0.74:0.86",)


@pytest.mark.parametrize("text, message", [
    ("[plant]\nmass = 1.0\n", "unknown plant parameter 'mass'"),
    ("[plant]\ncart_mass = -1.0\n", "cart_mass"),
    ("[plant]\ncart_mass = 'heavy'\n", "plant.cart_mass must be float"),
    ("[plant]\ncart_mass = 1.0\n[intervals]\ncart_mass = [0.2, 0.5]\n", "does not hold plant.cart_mass"),
    ("[plant]\n[intervals]\ncart_mass = [0.5]\n", "intervals.cart_mass must be"),
    ("[rig]\n", "unknown section [rig]"),
    ("not toml = = =\n", "not valid TOML"),
])
def test_a_bad_rig_file_is_refused_in_one_line_naming_the_field(tmp_path, capsys, text, message):
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_rig(path)
    assert main(["simulate", "--rig", str(path), "--duration", "0.1"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_training_on_a_rig_draws_its_identified_parameters_from_their_intervals(tmp_path):
    from invpend.runs.config_file import RIG_SPREAD, resolve, to_toml
    from invpend.training.presets import HARDWARE

    rig = RigFile(PlantParams(cart_mass=0.8, pole_mass=0.12, track_limit=0.4, theta_counts=2048.0),
                  {"cart_mass": (0.79, 0.81), "pole_mass": (0.11, 0.13)}, {"cart_mass": True, "pole_mass": True},
                  ("track_limit", "theta_counts"))
    write_rig(tmp_path / "rig.toml", rig)
    cfg = resolve("improved-ddpg", "hardware", rig=tmp_path / "rig.toml")
    assert cfg.plant == rig.plant and cfg.rig == str(tmp_path / "rig.toml")
    names = [r.split("=")[0] for r in cfg.randomize]
    assert "theta_counts" not in names  # a fact of the rig: its encoder is what it is
    assert f"cart_mass=0.79-{RIG_SPREAD * 0.8:g}" not in cfg.randomize
    lo, hi = (float(v) for v in dict(r.split("=") for r in cfg.randomize)["pole_mass"].split(":"))
    assert lo == pytest.approx(0.11 - RIG_SPREAD * 0.12) and hi == pytest.approx(0.13 + RIG_SPREAD * 0.12)
    kept = [r for r in HARDWARE if r.split("=")[0] not in ("pole_mass", "theta_counts")]
    assert set(kept) <= set(cfg.randomize)
    assert 'rig = "' in to_toml(cfg)
    assert "rig =" not in to_toml(resolve("improved-ddpg", "hardware"))  # a run without one writes what it did
    # a controller for a real rig keeps the guard it trains behind, unless told otherwise
    assert not cfg.policy_guard and resolve("improved-ddpg", "efficient", rig=tmp_path / "rig.toml").policy_guard
    assert not resolve("improved-ddpg", "efficient", rig=tmp_path / "rig.toml", policy_guard=False).policy_guard
    assert not resolve("improved-ddpg", "efficient", rig=tmp_path / "rig.toml", track_guard=False).policy_guard


def test_a_run_on_a_rig_is_judged_on_plants_drawn_from_its_intervals(tmp_path):
    """Trained on the fitted plant alone (the efficient preset), the policy kept must hold the suite also on rigs
    the fit allows: the validation's plants are drawn from the intervals themselves, not widened."""
    from invpend.runs.config_file import resolve
    from invpend.training.validation import DRAWN_PLANTS, EPISODES, drawn_plants, track_limits

    rig = RigFile(PlantParams(cart_mass=0.8, pole_mass=0.12, track_limit=0.4, theta_counts=2048.0),
                  {"cart_mass": (0.79, 0.81), "pole_mass": (0.11, 0.13), "cart_friction": (0.0, 0.5)},
                  {"cart_mass": True, "pole_mass": True, "cart_friction": False}, ("track_limit", "theta_counts"))
    write_rig(tmp_path / "rig.toml", rig)
    cfg = resolve("sac", "efficient", rig=tmp_path / "rig.toml")
    assert not cfg.randomize and cfg.validate_on == "randomised"
    assert cfg.validate_ranges == ("cart_mass=0.79:0.81", "pole_mass=0.11:0.13")  # not the friction: not identified
    plants = drawn_plants(cfg)
    masses = np.asarray(plants.constants.cart_mass)
    assert masses.shape == (DRAWN_PLANTS,) and (masses >= 0.79).all() and (masses <= 0.81).all()
    assert np.ptp(masses) > 0.005 and len(track_limits(cfg)) == (1 + DRAWN_PLANTS) * EPISODES
    assert resolve("sac", "efficient", rig=tmp_path / "rig.toml", validate_on="nominal").validate_ranges == ()
    # a preset that validates on the plants it trains on keeps them (the rig's widened intervals among them)
    hardware = resolve("improved-ddpg", "hardware", rig=tmp_path / "rig.toml")
    assert hardware.validate_on == "randomised" and hardware.validate_ranges == ()
    assert hardware.validation_ranges == hardware.randomization


def test_validation_ranges_are_checked_as_training_ranges_are():
    from invpend.training.config import TrainConfig

    for bad, words in ((dict(validate_ranges=("pole_mass=0.1:0.3",)), "validate_on = 'randomised'"),
                       (dict(validate_on="randomised"), "needs randomize or validate_ranges"),
                       (dict(validate_on="randomised", validate_ranges=("pole_mass=-1:0.3",)), "pole_mass"),
                       (dict(validate_on="randomised", validate_ranges=("pole_mass=0.1:0.2", "pole_mass=0.2:0.3")),
                        "validate_ranges names a variable twice"),
                       (dict(validate_on="randomised", validate_ranges="pole_mass=0.1:0.2"), "list of")):
        with pytest.raises(InvalidValue, match=words):
            TrainConfig(**bad)


def test_a_rig_whose_dry_friction_turns_sharply_trains_on_positive_speeds(tmp_path):
    """MuJoCo's rails fit the dry friction's speed at its bound, 1 mm/s, with an interval reaching down past it:
    widened for training it must stay a plant (v_c > 0), or ``--preset hardware`` refuses its own rig file."""
    from invpend.rig.rigfile import randomisation
    from invpend.rig.variation import parse_range

    plant = PlantParams(coulomb_friction=0.3, coulomb_speed=0.03, track_limit=0.4)
    rig = RigFile(plant, {"coulomb_speed": (0.001, 0.06)}, {"coulomb_speed": True}, ("track_limit",))
    (spec,) = randomisation(rig, spread=0.05)
    name, lo, hi = parse_range(spec, plant)
    assert name == "coulomb_speed" and lo == pytest.approx(0.001) and hi == pytest.approx(0.0615)


@pytest.mark.slow
def test_energy_lqr_on_a_short_rail_stays_on_it(capsys):
    """The issue's example: the paper's plant on a 2 m rail. Before, energy-LQR left it (x = 1.08 m)."""
    import json

    assert main(["simulate", "--controller", "energy-lqr", "--set", "track_limit=1.0", "--duration", "15",
                 "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["balanced"] and not m["left_track"]
    assert m["run_max_abs_x"] <= 0.85 * 1.0  # the design's margin, over the whole run
    assert m["run_max_abs_x"] >= m["max_abs_x"]


@pytest.mark.parametrize("theta", [math.pi - 0.3, 0.05])  # pumping, and caught (LQR would push on to catch)
def test_the_rail_aware_swing_up_brakes_a_cart_that_could_not_stop_before_the_rails_end(theta):
    """Beneath the pump and the catch, the guard of the rail's ends: a catch lost on a rig the model misses would
    otherwise drive the cart off the rail (MuJoCo's rig 5 of ``bench/own_rig.py --drawn 12 --single``: 6 m)."""
    from invpend.controllers.lqr import RailSwingUp

    plant = PlantParams(track_limit=0.4)
    gains = {"energy_gain": 2.0, "max_acceleration": 25.0, "position_gain": 160.0, "velocity_gain": 25.0,
             "amplitude": 0.2, "catch_level": 3.0, "energy_target": 0.0}
    controller = RailSwingUp(plant, gains)
    for sign in (1.0, -1.0):
        controller.reset()
        assert controller(0.0, [sign * 0.3, sign * 2.0, theta, 0.0]) == -sign * plant.force_limit
        controller.reset()  # slow enough to stop: the law's own command, short of full force the other way
        assert controller(0.0, [sign * 0.3, sign * 0.3, theta, 0.0]) != -sign * plant.force_limit


HEAVY_POLE = dict(cart_mass=0.57, pole_mass=0.28, pole_half_length=0.43, track_limit=0.525, cart_friction=1.84,
                  coulomb_friction=0.23, pivot_friction=0.0014, actuator_lag=0.017, force_deadband=0.36,
                  theta_counts=4096.0)
"""Rig 3 of ``bench/rail_designs.py`` (seed 0): a heavy pole on a 1.05 m rail, where the position reference pumped
slowly and caught the pole at 14.6 to 23.3 s from four starts and never from the fifth."""


def test_the_rail_aware_swing_up_holds_a_heavy_pole_from_every_start():
    """Designed on a model off by 2 %, the swing-up holds the rig from five starts near hanging, each up within
    10 s: above the horizontal the cart's acceleration pumps (``ENERGY_PUMP``), and which pass the pole is caught on
    no longer turns on the start's hundredths of a radian."""
    from invpend.controllers.lqr import RailSwingUp
    from invpend.evaluation.metrics import metrics
    from invpend.evaluation.simulate import simulate

    true = PlantParams(**HEAVY_POLE)
    controller = RailSwingUp(true.replace(cart_mass=0.58, pole_mass=0.275))
    for offset in np.linspace(-0.04, 0.04, 5):
        m = metrics(simulate(controller, true, initial_state=(0.0, 0.0, math.pi + offset, 0.0), duration=15.0))
        assert m.balanced and m.run_max_abs_x <= true.track_limit and m.swing_up_time < 10.0, offset


def test_a_run_that_leaves_the_rail_says_so_over_the_whole_run(capsys):
    import json

    # the classic swing-up, designed for the paper's rail, on a rail of 2 m
    assert main(["simulate", "--controller", "energy-lqr", "--set", "track_limit=1.0", "--model", "track_limit=3.5",
                 "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["left_track"] and not m["balanced"] and m["run_max_abs_x"] > 1.0


def _identify(true: PlantParams, engine: str):
    """Two stages of 10 s: a cautious signal on the guess, then a stronger one on the first fit; both fitted."""
    from invpend.identify.excite import play_mujoco
    from invpend.identify.fit import identify

    facts = _facts(true)
    record = play_mujoco if engine == "mujoco" else play
    first = record(excitation(facts, 10.0), true)
    rough = identify(first, facts)
    second = record(excitation(rough.plant, 10.0, seed=1, variants=IDENTIFIED_VARIANTS), true)
    assert np.max(np.abs(first.x)) < true.track_limit and np.max(np.abs(second.x)) < true.track_limit
    return identify([first, second], facts, guess=rough.plant)


def _holds(controller, true: PlantParams, engine: str) -> tuple[bool, float]:
    from invpend.envs.task import initial_state
    from invpend.evaluation.metrics import metrics
    from invpend.evaluation.simulate import simulate

    if engine == "mujoco":
        from invpend.evaluation.mujoco_engine import simulate as simulate_mujoco

        traj = simulate_mujoco(controller, true, duration=30.0)
    else:
        traj = simulate(controller, true, initial_state=initial_state("hanging"), duration=30.0)
    m = metrics(traj)
    return m.balanced, m.run_max_abs_x


ENGINES = ["invpend", pytest.param("mujoco", marks=pytest.mark.skipif(
    __import__("importlib").util.find_spec("mujoco") is None, reason="needs the compare extra's mujoco"))]




@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name", list(RIGS))
def test_from_20_seconds_of_an_unknown_rig_to_a_swing_up_that_holds_it(name, engine):
    """The goal: masses and the pole's length within 10 % from 20 s of data, and a swing-up designed on the fitted
    model that holds the true rig, inside its rail."""
    from invpend.controllers.registry import make_controller

    true = PlantParams(**RIGS[name])
    fit = _identify(true, engine)
    for field in ("cart_mass", "pole_mass", "pole_half_length"):
        assert fit.values[field] == pytest.approx(getattr(true, field), rel=0.10), field
        assert fit.identified[field]
    assert fit.fit_seconds + fit.held_out_seconds == 20.0
    if engine == "invpend":  # the model's own dry friction (MuJoCo's is another, a constraint that sticks)
        assert fit.values["coulomb_speed"] == pytest.approx(true.coulomb_speed, rel=0.2)
    held, reach = _holds(make_controller("energy-lqr", fit.plant), true, engine)
    assert held and reach <= true.track_limit


@pytest.mark.slow
def test_what_the_log_does_not_excite_is_reported_as_not_identified(float64):
    """A push that never reverses: the cart always runs forward and the command never nears zero, so the dead zone
    (which takes a constant off the command) and the dry friction (a constant against the motion) act as one
    offset, and so does a constant force on the cart: none of the three is pinned down, and each is reported so. The
    pole's swing still shows its length."""
    from invpend.identify.fit import identify

    true = PlantParams(**RIGS["heavy-cart"])
    t = np.arange(500) * CONTROL_PERIOD
    fit = identify(play(1.5 + 0.8 * np.sin(2 * np.pi * t / 1.2), true), _facts(true))
    assert not any(fit.identified[n] for n in ("force_deadband", "coulomb_friction", "force_offset"))
    for name in ("force_deadband", "coulomb_friction"):
        lo, hi = fit.intervals[name]
        assert hi - lo > 0.3  # wide: an honest "the log cannot tell"
    assert fit.identified["pole_half_length"]
    assert fit.values["pole_half_length"] == pytest.approx(true.pole_half_length, rel=0.02)


@pytest.mark.slow
def test_identify_and_excite_from_the_command_line(tmp_path, capsys):
    """excite (a first stage), excite --simulate for its log, identify with a figure, and the rig file's controller."""
    import json

    true = tmp_path / "true.toml"
    write_rig(true, RigFile(PlantParams(**RIGS["heavy-cart"])))
    facts = [a for k, v in FACTS.items() for a in ("--set", f"{k}={v}")]
    assert main(["excite", *facts, "--duration", "10", "--out", str(tmp_path / "signal.csv")]) == 0
    assert (tmp_path / "signal.csv").read_text().startswith("t,command\n")
    assert main(["excite", *facts, "--duration", "10", "--out", str(tmp_path / "log1.csv"), "--simulate",
                 str(true)]) == 0
    assert main(["identify", str(tmp_path / "log1.csv"), *facts, "--out", str(tmp_path / "rough.toml")]) == 0
    assert main(["excite", "--rig", str(tmp_path / "rough.toml"), "--duration", "10", "--seed", "1",
                 "--out", str(tmp_path / "log2.csv"), "--simulate", str(true)]) == 0
    capsys.readouterr()
    assert main(["identify", str(tmp_path / "log1.csv"), str(tmp_path / "log2.csv"), *facts, "--out",
                 str(tmp_path / "rig.toml"), "--plot", str(tmp_path / "fit.png"), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["seconds_fitted"] + record["seconds_held_out"] == 20.0
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    rig = load_rig(tmp_path / "rig.toml")
    assert set(rig.facts) == set(FACTS)
    assert rig.plant.cart_mass == pytest.approx(0.8, rel=0.05)
    assert main(["simulate", "--rig", str(tmp_path / "rig.toml"), "--duration", "20", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["balanced"]


def test_the_gymnasium_env_runs_a_rig_file(tmp_path):
    import gymnasium as gym

    import invpend

    write_rig(tmp_path / "rig.toml", RigFile(PlantParams(**RIGS["long-pole"])))
    env = gym.make(invpend.ENV_ID, rig_file=str(tmp_path / "rig.toml"))
    assert env.unwrapped.params == PlantParams(**RIGS["long-pole"])
    env.reset(seed=0)
    steps = 0
    while True:  # a full push ends the episode where the rig's rail of 1.2 m does, not the paper's 7 m
        _, _, terminated, truncated, _ = env.step(np.ones(1, np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert terminated and abs(env.unwrapped.state[0]) > 0.6 and steps < 60
    with pytest.raises(InvalidValue, match="not both"):
        gym.make(invpend.ENV_ID, rig_file=str(tmp_path / "rig.toml"), params=PlantParams())
