"""The reference firmware, built for the host against its hardware header and driven through the link protocol:
in PC mode ``invpend run`` swings the rig up through it, in on-board mode its exported controller does so alone, and
its watchdog zeroes the motor when the PC falls silent."""

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from firmware_rig import FirmwareRig, build

from invpend.deploy.link import UdpLink
from invpend.deploy.loop import connect
from invpend.deploy.protocol import Command, Reading, Sample
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, load_rig, write_rig

pytestmark = pytest.mark.slow


@pytest.fixture
def rig_path(tmp_path):
    path = tmp_path / "rig.toml"
    write_rig(path, RigFile(PlantParams(track_limit=1.0, x_resolution=1e-5, theta_counts=4096)))
    return path


def _upright(state):
    return math.cos(state[2]) > math.cos(0.2)


def test_pc_mode_invpend_run_swings_the_rig_up_through_the_firmware(tmp_path, rig_path):
    binary = build(tmp_path, "energy-lqr", rig_path)
    with FirmwareRig(binary, rig_path) as board:
        done = subprocess.run([sys.executable, "-m", "invpend", "run", "--rig", str(rig_path), "--link", board.link,
                               "--controller", "energy-lqr", "--duration", "15", "--log", str(tmp_path / "run.csv"),
                               "--json"], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["balanced"]
        followed = [value for _, value, enabled, _ in board.commands if enabled]
    log = np.genfromtxt(tmp_path / "run.csv", delimiter=",", names=True, dtype=None, encoding=None)
    sent = log["command"][log["lost"] == 0]
    # the board applied what the PC sent it, in order, in float32 (a command may still be in flight at the end)
    assert len(followed) >= len(sent) - 5
    assert np.allclose(followed[:len(sent) - 5], sent[:len(sent) - 5], rtol=1e-6, atol=1e-7)
    assert not board.plant.enabled  # the run's end disabled the motor


def test_on_board_mode_the_exported_controller_swings_the_rig_up_alone(tmp_path, rig_path):
    binary = build(tmp_path, "energy-lqr", rig_path)
    with FirmwareRig(binary, rig_path, onboard=True) as board:
        link = UdpLink("127.0.0.1", int(board.link.rsplit(":", 1)[1]))
        link.send(Command(0, 0.0, True))  # armed
        time.sleep(12)
        assert _upright(board.plant.state) and abs(board.plant.state[0]) < 1.0
        link.send(Command(1, 0.0, False))
        time.sleep(0.2)
        assert not board.plant.enabled
        link.close()


def _enabled_then_off(commands, sent):
    """The board's times of the first enabling command read after ``sent`` and of the first disabling one after it."""
    after = [(board_s, enabled) for t, _, enabled, board_s in list(commands) if t >= sent]
    on = next((board_s for board_s, enabled in after if enabled), None)
    off = next((board_s for board_s, enabled in after if on is not None and not enabled and board_s > on), None)
    return (on, off) if off is not None else None


def test_the_watchdog_zeroes_the_motor_when_the_pc_falls_silent(tmp_path, rig_path):
    binary = build(tmp_path, "lqr", rig_path)
    with FirmwareRig(binary, rig_path) as board:
        link = UdpLink("127.0.0.1", int(board.link.rsplit(":", 1)[1]))
        hello, _ = connect(link, load_rig(rig_path), board.link)
        assert hello.period == pytest.approx(0.02) and hello.mode == 0
        sent = time.monotonic()
        link.send(Command(1, 0.2, True))
        # ten periods without a command; the board's lines are read by the PC when it gets to them, so the board's own
        # clock times the watchdog and the connect's disabling command may still be read after `sent`
        end = sent + 2
        while time.monotonic() < end and not _enabled_then_off(board.commands, sent):
            time.sleep(0.02)
        on, off = _enabled_then_off(board.commands, sent)
        assert 0.05 <= off - on <= 0.05 + 0.021 + 0.01  # 2.5 periods, on the board's tick (20 ms) and its lateness
        link.send(Sample(2))
        reading = None
        end = time.monotonic() + 1
        while reading is None and time.monotonic() < end:
            frame = link.receive(0.1)
            reading = frame if isinstance(frame, Reading) else None
        assert reading is not None and reading.flag("watchdog") and not reading.flag("enabled")
        link.close()
