"""``invpend run`` against ``invpend emulate`` on loopback: controllers swing up and hold emulated rigs through a
lossy, late link; every way out zeroes the command and leaves a whole log; a played excitation's log identifies the
rig it was played on."""

import json
import signal
import time

import numpy as np
import pytest
from rig_emulation import REAL_FIT, emulated, invpend, read_run

from invpend.deploy.emulator import LinkEffects
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, load_rig, write_rig

pytestmark = pytest.mark.slow


def _held(log, seconds=5.0):
    """The pole within 0.2 rad of upright over the log's last ``seconds``, and the cart on its rail all run."""
    theta = np.remainder(log["theta"] + np.pi, 2 * np.pi) - np.pi
    period = log["t"][1] - log["t"][0]
    tail = theta[-int(seconds / period):]
    tail = tail[np.isfinite(tail)]
    return tail.size > 0 and np.max(np.abs(tail)) < 0.2


def _lossy(period, latency=None):
    """A period of latency, 2 ms of jitter and 1 % of frames lost each way. Which frames go is fixed by the seed
    (frame by frame, whatever the timing). Two readings (or commands) in a row lost rightly stop the run (the
    supervisor, the rig's watchdog): at 1 % each way a 25 s run at 20 ms meets that with a chance of about 1 in 3, so
    the link taken is the first seed's whose 25 s lose frames but never two in a row."""
    n = int(25 / period) + 200

    def rides_through(seed):
        effects = LinkEffects(period if latency is None else latency, 0.002, 0.01, seed)
        readings = np.array([effects.lost(2, k, 0) or effects.lost(0x82, k, 1) for k in range(n)])
        commands = np.array([effects.lost(3, k, 0) for k in range(n)])
        return readings.sum() > 5 and not any(np.any(g[1:] & g[:-1]) for g in (readings, commands))

    seed = next(s for s in range(100) if rides_through(s))
    return ["--latency", f"{period if latency is None else latency:g}", "--jitter", "0.002", "--drop", "0.01", "--seed",
            str(seed)]


@pytest.mark.parametrize("rig", ["paper", "real-fit"])
def test_energy_lqr_swings_up_and_holds_an_emulated_rig_through_a_lossy_late_link(tmp_path, rig):
    if rig == "paper":
        path = tmp_path / "paper.toml"
        write_rig(path, RigFile(PlantParams()))
    else:
        path = REAL_FIT
    period = load_rig(path).plant.control_period
    with emulated(path, *_lossy(period)) as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--controller", "energy-lqr", "--duration", "25",
                       "--log", str(tmp_path / "run.csv"), "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    log = read_run(tmp_path / "run.csv")
    assert summary["balanced"] and _held(log)
    assert summary["lost"] == int(log["lost"].sum()) > 0  # the link lost readings, marked, never a gap
    assert np.allclose(np.diff(log["t"]), period)
    assert summary["max_abs_x_m"] < load_rig(path).plant.track_limit
    assert summary["round_trip"]["p50_ms"] > 1000 * period  # the latency was there


def test_a_kept_policy_holds_the_emulated_paper_plant_through_a_lossy_late_link(tmp_path, efficient_run):
    """The efficient preset's kept policy, a controller of the validation suite, trained without the link."""
    run = efficient_run
    path = tmp_path / "paper.toml"
    write_rig(path, RigFile(PlantParams()))
    with emulated(path, *_lossy(0.02)) as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--controller", f"policy:{run.out}",
                       "--duration", "25", "--log", str(tmp_path / "run.csv"), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["balanced"] and _held(read_run(tmp_path / "run.csv"))


def test_the_emulator_stopped_mid_run_zeroes_the_command_and_ends_in_one_line(tmp_path):
    path = tmp_path / "paper.toml"
    write_rig(path, RigFile(PlantParams()))
    with emulated(path, "--duration", "8") as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--controller", "energy-lqr", "--duration", "25",
                       "--log", str(tmp_path / "run.csv"))
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("invpend: stopped: no reading from the rig") and "Traceback" not in done.stderr
    log = read_run(tmp_path / "run.csv")
    assert log["supervisor"][-1] == "stop" and log["command"][-1] == 0.0
    heard = np.flatnonzero(log["lost"] == 0)[-1]
    assert log["t"][-1] - log["t"][heard] <= 3 * 0.02 + 1e-9  # the command zeroed within two periods and a half
    assert 5 < log["t"][heard] < 9  # the log holds every row up to the end


def test_ctrl_c_disables_the_rig_and_exits_130_with_the_log_whole(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "paper.toml"
    write_rig(path, RigFile(PlantParams()))
    with emulated(path) as (link, _):
        run = subprocess.Popen([sys.executable, "-m", "invpend", "run", "--rig", str(path), "--link", link,
                                "--controller", "energy-lqr", "--duration", "25", "--log", str(tmp_path / "run.csv")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(6)
        run.send_signal(signal.SIGINT)
        _, err = run.communicate(timeout=10)
    assert run.returncode == 130, err
    assert err.strip().splitlines()[-1] == "invpend: stopped: interrupted (Ctrl-C)"
    log = read_run(tmp_path / "run.csv")
    assert log["supervisor"][-1] == "stop" and log["command"][-1] == 0.0 and len(log) > 50


def test_the_serial_path_through_a_pseudo_terminal(tmp_path):
    path = tmp_path / "paper.toml"
    write_rig(path, RigFile(PlantParams()))
    with emulated(path, link="pty") as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--controller", "energy-lqr", "--duration", "10",
                       "--log", str(tmp_path / "run.csv"), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["balanced"]


def test_a_rig_whose_hello_disagrees_with_the_rig_file_is_refused_in_one_line(tmp_path):
    true, model = tmp_path / "true.toml", tmp_path / "model.toml"
    write_rig(true, RigFile(PlantParams(control_period=0.01)))
    write_rig(model, RigFile(PlantParams()))
    with emulated(true) as (link, _):
        done = invpend("run", "--rig", str(model), "--link", link, "--controller", "lqr", "--duration", "1",
                       "--log", str(tmp_path / "run.csv"))
    assert done.returncode == 2
    assert done.stderr.strip() == (f"invpend: error: the rig at {link} runs at a period of 10 ms, the rig file at "
                                   "20 ms (control_period)")


def test_play_then_identify_recovers_the_emulated_rig(tmp_path):
    """The lab's loop: excite, run --play on the rig over a link that loses frames, identify what it logged (around
    the lost rows)."""
    true = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.3, track_limit=0.4, cart_friction=0.5,
                       x_resolution=2e-5, theta_counts=4096)
    path = tmp_path / "rig.toml"
    write_rig(path, RigFile(true))
    facts = ["--set", "track_limit=0.4", "--set", "x_resolution=2e-5", "--set", "theta_counts=4096"]
    assert invpend("excite", *facts, "--duration", "20", "--out", str(tmp_path / "signal.csv")).returncode == 0
    with emulated(path, *_lossy(0.02, latency=0.005)) as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--play", str(tmp_path / "signal.csv"),
                       "--duration", "20", "--log", str(tmp_path / "run.csv"))
    assert done.returncode == 0, done.stderr
    assert read_run(tmp_path / "run.csv")["lost"].sum() > 0
    fitted = invpend("identify", str(tmp_path / "run.csv"), *facts, "--out", str(tmp_path / "fit.toml"), "--json")
    assert fitted.returncode == 0, fitted.stderr
    plant = load_rig(tmp_path / "fit.toml").plant
    for name in ("cart_mass", "pole_mass", "pole_half_length"):
        assert abs(getattr(plant, name) / getattr(true, name) - 1) < 0.10, (name, getattr(plant, name))


def _full_push(tmp_path, seconds=3.0):
    signal = tmp_path / "push.csv"
    t = np.arange(int(seconds / 0.02)) * 0.02
    signal.write_text("t,command\n" + "".join(f"{v:.2f},{15.0}\n" for v in t))
    return signal


def test_the_software_limit_keeps_a_cart_pushed_in_full_off_its_end_stop(tmp_path):
    path = tmp_path / "rig.toml"
    write_rig(path, RigFile(PlantParams(track_limit=0.4)))
    with emulated(path) as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--play", str(_full_push(tmp_path)),
                       "--duration", "3", "--log", str(tmp_path / "run.csv"), "--json")
    assert done.returncode == 0, done.stderr
    log = read_run(tmp_path / "run.csv")
    assert (log["supervisor"] == "guard").sum() > 5
    assert np.nanmax(log["x"]) < 0.4 - 0.001  # short of the end switch
    with emulated(path) as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--play", str(_full_push(tmp_path)),
                       "--duration", "3", "--log", str(tmp_path / "run.csv"), "--no-guard")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith("invpend: stopped: the cart struck the positive end switch")
    assert read_run(tmp_path / "run.csv")["command"][-1] == 0.0


def test_mujoco_as_the_emulated_rig(tmp_path):
    pytest.importorskip("mujoco")
    path = tmp_path / "paper.toml"
    write_rig(path, RigFile(PlantParams()))
    with emulated(path, "--engine", "mujoco") as (link, _):
        done = invpend("run", "--rig", str(path), "--link", link, "--controller", "energy-lqr", "--duration", "10",
                       "--log", str(tmp_path / "run.csv"), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["balanced"] and _held(read_run(tmp_path / "run.csv"), 3.0)
