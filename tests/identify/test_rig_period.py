"""The control period is a fact of the rig, and logs of real rigs come at their own period, in their own unit, with
their sensor's offset and their end stops: read, checked against the facts, and fitted."""

import math
from pathlib import Path

import numpy as np
import pytest

from invpend.cli import main
from invpend.errors import InvalidValue
from invpend.identify.conventions import check_sensors
from invpend.identify.log import RigLog, check_against, pole_zero, read_log, write_log, zeroed
from invpend.rig.params import PlantParams

REAL_LOG = Path(__file__).resolve().parents[3] / "shared" / "real-logs" / "sensorsini-step-2022" / "log.csv"


def _log(period, seconds=6.0, jitter=0.0, seed=0):
    n = int(round(seconds / period))
    t = np.arange(n) * period + np.random.default_rng(seed).uniform(-jitter, jitter, n) * period
    return RigLog(t, np.sin(t), np.zeros(n), np.full(n, math.pi))


def _write(path, log):
    with open(path, "w") as f:
        f.write("t,command,x,theta\n")
        for row in zip(*log[:4], strict=True):
            f.write(",".join(f"{v:.9g}" for v in row) + "\n")


@pytest.mark.parametrize("period", [0.001, 0.005, 0.021, 0.05])
def test_a_log_at_its_own_period_is_read_with_its_period(tmp_path, period):
    write_log(tmp_path / "log.csv", _log(period))
    log = read_log(tmp_path / "log.csv")
    assert log.period == pytest.approx(period) and log.seconds == pytest.approx(6.0, rel=1e-2)


def test_time_stamps_that_jitter_by_a_few_percent_are_taken_and_the_jitter_told(tmp_path):
    _write(tmp_path / "log.csv", _log(0.01, jitter=0.015))
    log = read_log(tmp_path / "log.csv")
    assert log.period == pytest.approx(0.01, rel=0.01) and 0.01 < log.jitter <= 0.05
    _write(tmp_path / "bad.csv", _log(0.01, jitter=0.2))
    with pytest.raises(InvalidValue, match="more than 5% off"):
        read_log(tmp_path / "bad.csv")


def test_a_log_faster_than_2_khz_or_slower_than_20_hz_is_refused(tmp_path):
    for period in (1e-4, 0.1):
        write_log(tmp_path / "log.csv", _log(period, seconds=20.0))
        with pytest.raises(InvalidValue, match="invpend takes logs of 0.5 to 50 ms"):
            read_log(tmp_path / "log.csv")


def test_readings_beyond_the_rail_or_commands_beyond_the_limit_are_refused_before_any_fit(tmp_path, capsys):
    log = _log(0.02)
    facts = PlantParams(track_limit=0.2, force_limit=2.0)
    with pytest.raises(InvalidValue, match="beyond the rail"):
        check_against(log._replace(x=np.linspace(0, 0.3, len(log.t))), facts, "log.csv")
    with pytest.raises(InvalidValue, match="beyond the force limit"):
        check_against(log._replace(command=3 * log.command), facts, "log.csv")
    write_log(tmp_path / "log.csv", log._replace(command=3 * log.command))
    assert main(["identify", str(tmp_path / "log.csv"), "--set", "force_limit=2", "--out",
                 str(tmp_path / "rig.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "beyond the force limit" in err and not (tmp_path / "rig.toml").exists()
    assert main(["identify", str(tmp_path / "log.csv"), "--command-gain", "-1", "--out",
                 str(tmp_path / "rig.toml")]) == 2


def test_the_poles_zero_is_found_where_it_hangs_at_rest_and_a_wrong_convention_is_refused():
    log = _log(0.02)
    still = log._replace(command=0 * log.command)
    assert pole_zero(still._replace(theta=still.theta + 0.14), "log") == pytest.approx(0.14)
    fixed, offset = zeroed(still._replace(theta=still.theta - 0.05), "log")
    assert offset == pytest.approx(-0.05) and np.allclose(fixed.theta, math.pi)
    with pytest.raises(InvalidValue, match="counts as hanging"):
        pole_zero(still._replace(theta=still.theta * 0 + 0.02), "log")
    with pytest.raises(InvalidValue, match="degrees"):  # read before the zero (tests/identify/test_conventions.py)
        check_sensors(still._replace(theta=np.linspace(0, 360, len(log.t))), PlantParams(), "log")
    swinging = still._replace(theta=math.pi + 0.1 + 0.3 * np.sin(2 * math.pi * log.t))
    assert pole_zero(swinging, "log") == pytest.approx(0.1, abs=0.01)  # the swing's centre
    pushed = swinging._replace(x=0.1 * np.sin(3 * log.t))
    assert pole_zero(pushed, "log") == 0.0  # the cart always accelerating: no zero to read, none made up


def test_the_period_reaches_every_loop_from_the_plant():
    from invpend.envs.gym_env import CartPoleSwingUpEnv
    from invpend.envs.task import TaskConfig
    from invpend.training.config import TrainConfig

    plant = PlantParams(control_period=0.005)
    env = CartPoleSwingUpEnv(plant)
    assert env.dt == 0.005 and env.max_episode_steps == 5000 and env.metadata["render_fps"] == 200
    assert TrainConfig(plant=plant).episode_steps == 5000 and TaskConfig().steps(0.02) == 1250
    with pytest.raises(InvalidValue, match="control_period"):
        PlantParams(control_period=2.0)


def test_energy_lqr_swings_up_and_holds_at_5_ms():
    from invpend.controllers.registry import make_controller
    from invpend.envs.task import behavioural_success
    from invpend.evaluation.simulate import simulate

    plant = PlantParams(control_period=0.005)
    traj = simulate(make_controller("energy-lqr", plant, None), plant, duration=15.0)
    assert len(traj.t) == 3001 and traj.t[1] == pytest.approx(0.005)
    assert bool(behavioural_success(traj.states, plant.track_limit, dt=plant.control_period))


def test_a_policy_records_its_period_and_refuses_a_rig_of_another(tmp_path):
    from invpend.controllers.policy import load_policy, load_policy_controller, save_policy
    from invpend.errors import PolicyError

    params = {"params": {f"Dense_{i}": {"kernel": np.ones((a, b), np.float32) * 0.01, "bias": np.zeros(b, np.float32)}
                         for i, (a, b) in enumerate(((5, 8), (8, 1)))}}
    save_policy(tmp_path, "sac", 10.0, params, control_period=0.01)
    assert load_policy(tmp_path).control_period == 0.01
    load_policy_controller(tmp_path, PlantParams(control_period=0.01))
    with pytest.raises(PolicyError, match="acts every 10 ms"):
        load_policy_controller(tmp_path, PlantParams())


@pytest.mark.slow
@pytest.mark.parametrize(("period", "gain", "zero", "jitter"), [(0.001, 2.5, 0.0, 0.0), (0.005, 25.5, -0.05, 0.01),
                                                                (0.021, 1.0, 0.12, 0.02)])
def test_simulated_logs_at_other_periods_in_volts_or_with_an_offset_recover_their_rig(tmp_path, capsys, float64,
                                                                                      period, gain, zero, jitter):
    """A rig logged at 1 ms with its command in volts (2.5 N/V), at 5 ms in PWM duty (25.5 N at full duty) with time
    stamps jittering by 1 % and a pole sensor 0.05 rad off, or at 21 ms with jittering time stamps and a pole sensor
    0.12 rad off: the masses and length within 10 %."""
    from invpend.identify.excite import excitation, play

    true = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5,
                       coulomb_friction=0.3, actuator_lag=0.02, force_deadband=0.4, track_limit=0.4,
                       theta_counts=4096.0, x_resolution=2e-5, control_period=period)
    facts = PlantParams(track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5, control_period=period)
    log = play(excitation(facts, 20.0), true, seed=1)
    x = log.x
    t = log.t + np.random.default_rng(2).uniform(-jitter, jitter, len(log.t)) * period
    rest = int(round(0.5 / period))  # half a second hanging at rest first, where the pole's zero shows
    log = RigLog(np.concatenate([np.arange(rest) * period, t + rest * period]),
                 np.concatenate([np.zeros(rest), log.command / gain]),
                 np.concatenate([np.zeros(rest), x]), np.concatenate([np.full(rest, math.pi), log.theta]) + zero)
    _write(tmp_path / "log.csv", log)
    limit = facts.force_limit * 1.7  # in the command's unit (its limit: 10.2 V, full duty), or in newtons
    given = ["--command-limit", str(limit / gain)] if gain != 1.0 else ["--set", f"force_limit={limit}"]
    unit = {2.5: "V", 25.5: "duty", 1.0: "N"}[gain]
    assert main(["identify", str(tmp_path / "log.csv"), "--command-unit", unit, "--command-gain", str(gain),
                 "--set", "track_limit=0.4",
                 "--set", "theta_counts=4096", "--set", "x_resolution=2e-5", *given, "--out",
                 str(tmp_path / "rig.toml"), "--json"]) == 0
    import json

    from invpend.rig.rigfile import load_rig

    assert load_rig(tmp_path / "rig.toml").plant.force_limit == pytest.approx(limit)
    out = json.loads(capsys.readouterr().out)
    values = {r["parameter"]: r["value"] for r in out["parameters"]}
    for name in ("cart_mass", "pole_mass", "pole_half_length"):
        assert values[name] == pytest.approx(getattr(true, name), rel=0.10), (name, values)
    assert out["log_period_s"] == pytest.approx(period, rel=1e-3)
    assert out["fit_step_s"] == pytest.approx(0.005 if period == 0.001 else period, rel=1e-3)
    assert out["theta_offset_rad"][0] == pytest.approx(zero, abs=2e-3)


@pytest.mark.skipif(not REAL_LOG.exists(), reason="the shared real log is not on this machine")
def test_the_shared_real_log_is_read_at_its_period_and_its_poles_zero_found():
    log = read_log(REAL_LOG)
    assert log.period == pytest.approx(0.02) and log.seconds > 130
    check_against(log.scaled(4.5), PlantParams(track_limit=0.198, force_limit=4.5), str(REAL_LOG))
    # the pole swings about 7.8 degrees off pi while the cart runs at a steady speed: the sensor's offset
    assert math.degrees(pole_zero(log, str(REAL_LOG))) == pytest.approx(7.8, abs=0.5)


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.exists(), reason="the shared real log is not on this machine")
def test_the_shared_real_rig_is_identified_from_its_first_20_s_with_its_datasheets_facts(tmp_path, capsys):
    """SensorsINI's cart-pole (published: pole half-length 0.1975 m, pole 0.087 kg, cart 0.230 kg, 4.5 N at full
    duty, a rail of 0.198 m either side, cart friction 4.6 N*s/m): with the weighed pole as a fact (the cart's
    effective mass, its motor's inertia with it, fitted), the pole's length comes within 5 % and is identified, and
    the held-out angle within 4 degrees."""
    rows = REAL_LOG.read_text().splitlines()[:1001]
    (tmp_path / "log.csv").write_text("\n".join(rows) + "\n")
    facts = ["track_limit=0.198", "force_limit=4.5", "theta_counts=4096", "x_resolution=8.4e-5", "pole_mass=0.087"]
    assert main(["identify", str(tmp_path / "log.csv"), "--command-unit", "duty", "--command-gain", "4.5",
                 *(a for f in facts for a in ("--set", f)), "--out", str(tmp_path / "rig.toml"), "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    rows_ = {r["parameter"]: r for r in out["parameters"]}
    assert rows_["pole_half_length"]["value"] == pytest.approx(0.1975, rel=0.05)
    assert rows_["pole_half_length"]["identified"]
    assert 0.1 < out["theta_offset_rad"][0] < 0.2 and out["held_out_rms_theta_rad"] < math.radians(4)


@pytest.mark.parametrize(("flags", "message"), [
    (["--command-unit", "duty", "--command-limit", "-1", "--command-gain", "4.5"],
     "--command-limit must be a positive"),
    (["--command-unit", "duty", "--command-limit", "1", "--command-gain", "3", "--set", "force_limit=4.5"],
     "give 4.5 N per unit, not the command's gain 3"),
    (["--command-unit", "duty", "--command-limit", "0.5", "--set", "pole_mass=0.1"],
     "a command of 0.9 duty at t = 0 s is beyond the command's limit (0.5 duty)"),
    (["--command-unit", "duty", "--command-limit", "0.5", "--command-gain", "4"],
     "a command of 3.6 N at t = 0 s is beyond the force limit (2 N)"),
])
def test_the_force_limit_in_the_commands_unit_is_checked_against_the_log_and_the_gain(tmp_path, capsys, flags,
                                                                                     message):
    """--command-limit: the force limit in the command's unit (the gain times it), refused in one line where it is not
    positive, where it and the force limit in N give another gain than the one given, or where a command of the log
    exceeds it (in its unit while the gain is to be fitted)."""
    log = _log(0.02)
    write_log(tmp_path / "log.csv", log._replace(command=0.9 * np.sign(np.sin(log.t + 0.01))))
    assert main(["identify", str(tmp_path / "log.csv"), *flags, "--out", str(tmp_path / "rig.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "rig.toml").exists()


def test_a_command_in_volts_needs_its_gain_or_a_weighed_mass(tmp_path, capsys):
    write_log(tmp_path / "log.csv", _log(0.02))
    assert main(["identify", str(tmp_path / "log.csv"), "--command-unit", "V", "--out",
                 str(tmp_path / "rig.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot separate its gain from the masses" in err


@pytest.mark.slow
def test_a_logs_gain_is_fitted_with_the_cart_weighed_and_its_force_offset_found(float64):
    """A rig commanded in volts (2.5 N/V) with a constant 0.3 N on its cart (a tilted track): with the cart's mass
    weighed, the gain comes within 2 % and the offset within 0.05 N; without any mass the fit is refused."""
    from invpend.identify.excite import excitation, play
    from invpend.identify.fit import identify

    true = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5, coulomb_friction=0.3,
                       actuator_lag=0.02, track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5)
    facts = PlantParams(track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5, cart_mass=0.8)
    command = excitation(facts, 20.0)
    log = play(command + 0.3, true, seed=1)._replace(command=command / 2.5)
    with pytest.raises(InvalidValue, match="cannot separate"):
        identify(log, facts, command_gain=None)
    fit = identify(log, facts, known=("cart_mass",), command_gain=None, command_limit=6.0)
    assert fit.command_gain == pytest.approx(2.5, rel=0.02) and fit.identified["command_gain"]
    assert fit.plant.force_limit == pytest.approx(6.0 * fit.command_gain)  # 6 V of the supply, in N
    assert fit.force_offset == pytest.approx(0.3, abs=0.05)
    for name in ("pole_mass", "pole_half_length"):
        assert fit.values[name] == pytest.approx(getattr(true, name), rel=0.10)


@pytest.mark.slow
def test_a_reading_delay_of_a_quarter_period_or_two_periods_is_found(float64):
    """A rig whose commands act 5 ms late in a 20 ms log (simulated at 5 ms, each command held four periods, every
    fourth reading kept), and one whose act 40 ms late: the delay within 2 ms, the masses and length within 10 %."""
    from invpend.identify.excite import excitation, play
    from invpend.identify.fit import identify

    true = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5, coulomb_friction=0.3,
                       actuator_lag=0.02, force_deadband=0.4, track_limit=0.4, theta_counts=4096.0,
                       x_resolution=2e-5)
    facts = PlantParams(track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5)
    command = excitation(facts, 20.0)
    fine = play(np.repeat(command, 4), true.replace(control_period=0.005), delay=1, seed=1)
    late = RigLog(fine.t[::4], command, fine.x[::4], fine.theta[::4])
    for log, delay in ((late, 0.005), (play(command, true, delay=2, seed=1), 0.04)):
        fit = identify(log, facts)
        assert fit.reading_delay == pytest.approx(delay, abs=0.002)
        for name in ("cart_mass", "pole_mass", "pole_half_length"):
            assert fit.values[name] == pytest.approx(getattr(true, name), rel=0.10)


def test_a_log_finer_than_its_given_encoders_is_refused():
    log = _log(0.02)
    moving = log._replace(x=np.arange(len(log.t)) * 1e-5)
    check_against(moving, PlantParams(x_resolution=1e-5), "log.csv")
    with pytest.raises(InvalidValue, match="less than the given encoder's count"):
        check_against(moving, PlantParams(x_resolution=1e-4), "log.csv")
    swinging = log._replace(theta=math.pi + 0.001 * np.arange(len(log.t)))
    with pytest.raises(InvalidValue, match="theta moves by 0.001"):
        check_against(swinging, PlantParams(theta_counts=1024.0), "log.csv")


def test_end_stops_and_a_jumping_angle_are_cut_from_the_fit_as_a_cart_standing_still_is():
    from invpend.identify.fit import END_STOP, blocked_periods

    n = 200
    t = np.arange(n) * 0.02
    x = np.minimum(0.01 * np.arange(n), 0.4)  # runs into the stop at 0.4 m and stays there
    theta = math.pi + 0.2 * np.sin(t)
    theta[150:] += 2 * math.pi  # the sensor wraps
    blocked = blocked_periods(RigLog(t, np.ones(n), x, theta), 1e-5, 0.4)
    at_stop = np.flatnonzero(x >= 0.4 - END_STOP)[0]
    assert not blocked[: at_stop - 1].any() and blocked[at_stop:].all()
    free = RigLog(t, np.ones(n), 0.001 * np.arange(n), theta)
    assert np.flatnonzero(blocked_periods(free, 1e-5, 10.0)).tolist() == [149]
    # a cart that its friction brings to rest 3 mm from the end (1.6 m/s^2 at most, gently) strikes nothing: it is
    # cut only where it stands still
    coasting = 0.397 * (1 - np.exp(-t / 0.5))
    blocked = blocked_periods(RigLog(t, np.ones(n), coasting, math.pi + 0.2 * np.sin(t)), 1e-5, 0.4)
    near = np.flatnonzero(coasting[:-1] >= 0.4 - END_STOP)
    moving = near[np.abs(np.diff(coasting))[near] > 4e-5]
    assert len(moving) > 10 and not blocked[moving].any() and blocked[near[-1]]


@pytest.mark.slow
def test_a_log_whose_cart_strikes_its_end_stops_recovers_its_rig(float64, monkeypatch):
    """MuJoCo's cart driven into stiff stops at the rail's ends (the excitation four times too strong): the contacts
    are found and cut, and the masses and length come within 10 %; fitted through the contacts, the cart's mass is
    off by more than a third."""
    pytest.importorskip("mujoco")
    from invpend.identify import fit as fitting
    from invpend.identify.excite import excitation, play_mujoco

    true = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5, coulomb_friction=0.3,
                       actuator_lag=0.02, track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5)
    facts = PlantParams(track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5)
    log = play_mujoco(4.0 * excitation(facts, 20.0), true, end_stops=0.4, seed=1)
    assert fitting.end_stop_contacts(log, 0.4).sum() >= 3
    fit = fitting.identify(log, facts)
    for name in ("cart_mass", "pole_mass", "pole_half_length"):
        assert fit.values[name] == pytest.approx(getattr(true, name), rel=0.10), name
    monkeypatch.setattr(fitting, "end_stop_contacts", lambda log, track_limit: np.zeros(len(log.t) - 1, bool))
    through = fitting.identify(log, facts)
    assert abs(through.values["cart_mass"] / true.cart_mass - 1) > 0.33


def test_a_fast_log_is_fitted_in_steps_of_its_mean_commands_and_cut_where_any_of_its_rows_is_blocked():
    """At 1 kHz the fit steps 5 ms, each step holding the mean of its five commands (the same impulse), at every fifth
    reading; a contact with the end stop of 3 ms, between two of those readings, still cuts the step that holds it
    (with those of the 20 ms over which its acceleration is seen)."""
    from invpend.identify.fit import END_STOP, simulated

    n = 2000
    t = np.arange(n) * 0.001
    x = 0.1 * np.sin(2 * t)
    x[1001:1004] = 0.4 - END_STOP / 2  # a bounce off the stop between the readings kept at 1000 and 1005
    log = RigLog(t, np.arange(n, dtype=float), x, math.pi + 0.2 * np.sin(3 * t))
    coarse, blocked = simulated(log, 1e-5, 0.4)
    assert coarse.period == pytest.approx(0.005) and len(coarse.t) == n // 5 and len(blocked) == n // 5 - 1
    np.testing.assert_allclose(coarse.command[:3], [2.0, 7.0, 12.0])  # the means of rows 0-4, 5-9, 10-14
    cut = np.flatnonzero(blocked)  # the step of rows 1000-1004, and those the 20 ms the contact is seen over span
    assert 200 in cut and cut.min() >= 195 and cut.max() <= 205 and len(cut) == cut.max() - cut.min() + 1
    assert not np.any(np.abs(coarse.x) > 0.39)  # no reading kept shows the contact
    same, _ = simulated(RigLog(t[::20], t[::20], x[::20], log.theta[::20]), 1e-5, 0.4)
    assert same.period == pytest.approx(0.02) and len(same.t) == n // 20


def test_a_rig_file_carries_its_control_period(tmp_path):
    from invpend.rig.rigfile import RigFile, load_rig, write_rig

    write_rig(tmp_path / "rig.toml", RigFile(PlantParams(control_period=0.005, track_limit=0.3)))
    assert load_rig(tmp_path / "rig.toml").plant.control_period == 0.005
    assert "control_period = 0.005" in (tmp_path / "rig.toml").read_text()


def test_an_exported_policy_records_its_period(tmp_path):
    from invpend.controllers.policy import save_policy
    from invpend.export import export

    params = {"params": {f"Dense_{i}": {"kernel": np.ones((a, b), np.float32) * 0.01, "bias": np.zeros(b, np.float32)}
                         for i, (a, b) in enumerate(((5, 8), (8, 1)))}}
    (tmp_path / "run").mkdir()
    save_policy(tmp_path / "run", "sac", 10.0, params, control_period=0.005, estimates_velocities=True)
    export(tmp_path / "run", "c", tmp_path / "policy.c")
    header = (tmp_path / "policy.h").read_text()
    assert "every control period, 5 ms (200 Hz)" in header and "INVPEND_POLICY_PERIOD_S 0.005" in header
    onnx = pytest.importorskip("onnx")
    export(tmp_path / "run", "onnx", tmp_path / "policy.onnx")
    model = onnx.load(str(tmp_path / "policy.onnx"))
    period = next(i for i in model.graph.initializer if i.name == "period")
    assert onnx.numpy_helper.to_array(period) == pytest.approx(0.005)
    assert {p.key: p.value for p in model.metadata_props}["control_period"] == "0.005"


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.exists(), reason="the shared real log is not on this machine")
def test_a_force_limit_in_duty_on_a_gain_the_log_leaves_loose_is_said_so(tmp_path, capsys):
    """The real log's first 20 s in PWM duty, its gain fitted with only the light pole weighed: the rig file's force
    limit is the fitted gain times the full duty, and identify says that the gain, and the limit with it, is loose."""
    from invpend.rig.rigfile import load_rig

    rows = REAL_LOG.read_text().splitlines()[:1001]
    (tmp_path / "log.csv").write_text("\n".join(rows) + "\n")
    facts = ["track_limit=0.198", "theta_counts=4096", "x_resolution=8.4e-5", "pole_mass=0.087"]
    assert main(["identify", str(tmp_path / "log.csv"), "--command-unit", "duty", "--command-limit", "1",
                 *(a for f in facts for a in ("--set", f)), "--out", str(tmp_path / "rig.toml")]) == 0
    out = capsys.readouterr().out
    assert "note: the force limit" in out and "does not pin the gain down" in out
    rig = load_rig(tmp_path / "rig.toml")
    assert rig.plant.force_limit == pytest.approx(rig.fit["command_gain_n_per_unit"])
    assert rig.fit["command_limit"] == 1.0 and rig.fit["command_gain_fitted"]


def test_a_signal_for_a_rig_commanded_in_duty_is_the_force_over_its_gain(tmp_path, capsys):
    """excite --command-unit duty --command-gain 4.5: the signal for a force limit of 4.5 N (full duty) over 4.5, and
    --simulate's log in duty as identify reads it with the same flags; without a gain, refused in one line;
    --command-limit sets the guess's force limit, and so the signal's reach."""
    base = ["excite", "--set", "track_limit=0.4", "--duration", "6"]
    assert main([*base, "--set", "force_limit=4.5", "--out", str(tmp_path / "n.csv")]) == 0  # full duty: 4.5 N
    assert main([*base, "--command-unit", "duty", "--command-gain", "4.5", "--out", str(tmp_path / "duty.csv")]) == 0
    newtons = np.loadtxt(tmp_path / "n.csv", delimiter=",", skiprows=1)
    duty = np.loadtxt(tmp_path / "duty.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(duty[:, 1] * 4.5, newtons[:, 1], rtol=1e-8)
    (tmp_path / "true.toml").write_text("[plant]\ntrack_limit = 0.4\ncart_mass = 0.6\n")
    assert main([*base, "--command-unit", "duty", "--command-gain", "4.5", "--simulate", str(tmp_path / "true.toml"),
                 "--out", str(tmp_path / "log.csv")]) == 0
    np.testing.assert_allclose(read_log(tmp_path / "log.csv", min_seconds=1.0).command, duty[:, 1], rtol=1e-8)
    capsys.readouterr()
    assert main([*base, "--command-unit", "V", "--out", str(tmp_path / "v.csv")]) == 2
    assert "needs its gain" in capsys.readouterr().err and not (tmp_path / "v.csv").exists()
    assert main([*base, "--command-gain", "4.5", "--command-unit", "duty", "--command-limit", "0.1", "--out",
                 str(tmp_path / "weak.csv")]) == 0
    weak = np.loadtxt(tmp_path / "weak.csv", delimiter=",", skiprows=1)
    assert np.max(np.abs(weak[:, 1])) <= 0.1 + 1e-9 < np.max(np.abs(duty[:, 1]))
