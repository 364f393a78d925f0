"""A log's conventions read or refused before the fit (issue 52): a wrapped angle unwrapped, an angle counted 0
hanging, x or theta counted against the command, a stuck pole sensor, degrees, the same log twice and a number with
an underscore, each refused in one line from the log's own motion; a pole spinning in rad accepted."""

import math

import numpy as np
import pytest

from invpend.cli import main
from invpend.errors import InvalidValue
from invpend.identify.conventions import check_senses, check_sensors, unwrapped
from invpend.identify.excite import excitation, play
from invpend.identify.log import RigLog, write_log
from invpend.identify.prepare import prepared
from invpend.rig.params import PlantParams

RIG = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5, track_limit=0.4,
                  theta_counts=4096.0, x_resolution=2e-5)
FACTS = PlantParams(track_limit=0.4, theta_counts=4096.0, x_resolution=2e-5)


@pytest.fixture(scope="module")
def swinging() -> RigLog:
    """20 s of the excitation on a rig unlike the paper's: the pole hanging and swinging, the cart always busy."""
    return play(excitation(FACTS, 20.0), RIG, seed=0)


def test_a_log_in_invpends_conventions_passes(swinging):
    check_sensors(swinging, FACTS, "log")
    check_senses(swinging, FACTS, "log")
    assert unwrapped(swinging, "log") == (swinging, None)


@pytest.mark.parametrize("change, needle", [
    (lambda log: log._replace(theta=log.theta - math.pi), "counted 0 hanging"),
    (lambda log: log._replace(x=-log.x), "x counts the other way"),
    (lambda log: log._replace(theta=2 * math.pi - log.theta), "theta counts the other way"),
    (lambda log: log._replace(x=-log.x, theta=2 * math.pi - log.theta), "x and theta both count the other way"),
])
def test_a_sense_against_invpends_is_read_from_the_motion_and_refused(swinging, change, needle):
    with pytest.raises(InvalidValue, match=needle):
        check_senses(change(swinging), FACTS, "log")


def test_a_pole_counted_0_hanging_that_never_rests_is_refused_from_its_motion(tmp_path, swinging):
    """The cart never at rest: the pole's resting angle cannot tell the convention, its motion does."""
    busy = swinging.part(0, int(0.8 * len(swinging.t)))  # the excitation's quiet end cut off
    write_log(tmp_path / "log.csv", busy._replace(theta=busy.theta - math.pi))
    with pytest.raises(InvalidValue, match="0 hanging"):
        prepared([str(tmp_path / "log.csv")], FACTS, 1.0, None)


def test_an_angle_wrapped_at_pi_is_unwrapped_and_said(tmp_path):
    """A swing-up's pole passes over the top; an atan2 encoder wraps its angle there."""
    from invpend.controllers.registry import make_controller
    from invpend.evaluation.simulate import simulate

    plant = PlantParams(track_limit=3.5)
    traj = simulate(make_controller("energy-lqr", plant), plant, duration=12.0)
    theta = traj.states[:-1, 2]
    wrapped = np.remainder(theta + math.pi, 2 * math.pi) - math.pi
    assert (np.abs(np.diff(wrapped)) > math.pi).any()
    log = RigLog(traj.t[:-1], traj.force[:-1], traj.states[:-1, 0], wrapped)
    fixed, note = unwrapped(log, "log.csv")
    assert "wraps at +-pi" in note and "unwrapped" in note
    np.testing.assert_allclose(fixed.theta - fixed.theta[0], theta - theta[0], atol=1e-9)


def test_a_stuck_pole_sensor_is_refused(swinging):
    with pytest.raises(InvalidValue, match="sensor is stuck"):
        check_sensors(swinging._replace(theta=np.full_like(swinging.theta, math.pi)), FACTS, "log")


def test_degrees_are_refused_and_a_pole_spinning_in_rad_is_not(swinging):
    with pytest.raises(InvalidValue, match="degrees"):
        check_sensors(swinging._replace(theta=np.degrees(swinging.theta)), FACTS, "log")
    spinning = play(np.zeros(1250), PlantParams(track_limit=3.5), start=(0.0, 0.0, math.pi, 25.0))
    assert np.ptp(spinning.theta) > 2 * math.pi * 70  # about 80 turns in 25 s
    check_sensors(spinning, PlantParams(track_limit=3.5), "log")


def _refused(capsys, argv, needle):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("invpend: error: ") and needle in err, err


def test_the_same_log_twice_and_an_underscore_are_refused_on_the_command_line(tmp_path, capsys, swinging):
    write_log(tmp_path / "a.csv", swinging)
    (tmp_path / "b.csv").write_bytes((tmp_path / "a.csv").read_bytes())
    facts = ["--set", "track_limit=0.4", "--set", "theta_counts=4096", "--set", "x_resolution=2e-5"]
    out = tmp_path / "rig.toml"
    _refused(capsys, ["identify", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--out", str(out), *facts],
             "is log")
    lines = (tmp_path / "a.csv").read_text().splitlines()
    t, u, x, theta = lines[5].split(",")
    lines[5] = ",".join([t, "0_5", x, theta])
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    _refused(capsys, ["identify", str(tmp_path / "c.csv"), "--out", str(out), *facts], "line 6")
    assert not out.exists()


def test_a_bad_log_is_refused_before_the_fits_stack_loads(tmp_path):
    """The refusal comes in about a third of a second: neither JAX nor scipy.signal is imported to give it."""
    import subprocess
    import sys

    (tmp_path / "bad.csv").write_text("t,command,x,theta\n0,1,0_5,3\n")
    code = ("import sys; from invpend.cli import main; "
            f"rc = [main(['identify', {str(tmp_path / 'missing.csv')!r}, '--out', 'r.toml']), "
            f"main(['identify', {str(tmp_path / 'bad.csv')!r}, '--out', 'r.toml'])]; "
            "print(rc, 'jax' in sys.modules, 'scipy.signal' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert done.stdout.split() == ["[2,", "2]", "False", "False"], done.stdout + done.stderr
    assert "does not exist" in done.stderr and "line 2" in done.stderr
