"""The reference firmware's host build, compiled with an exported controller, its hardware a plant served from the
test's process (invpend's rig on the wall clock, :class:`invpend.deploy.emulator.RealTimePlant`)."""

from __future__ import annotations

import re
import shutil
import subprocess
import threading
import time
from pathlib import Path

from invpend.cli import main
from invpend.deploy.emulator import RealTimePlant
from invpend.rig.rigfile import load_rig

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
CC = shutil.which("cc") or "cc"
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]


def build(tmp_path: Path, controller: str, rig_path: Path) -> Path:
    """``invpend export`` of ``controller`` for the rig, then the host build against it: the binary."""
    assert main(["export", "--controller", controller, "--rig", str(rig_path), "--format", "c", "--out",
                 str(tmp_path / "controller.c")]) == 0
    binary = tmp_path / "invpend_rig_host"
    done = subprocess.run([CC, *FLAGS, f"-I{tmp_path}", str(FIRMWARE / "host" / "hal_host.c"),
                           str(FIRMWARE / "invpend_rig.c"), str(tmp_path / "controller.c"), "-o", str(binary), "-lm"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return binary


class FirmwareRig:
    """The host build running (``with FirmwareRig(...) as board``): ``board.link`` for the PC, ``board.plant`` the
    hardware it drives, ``board.commands`` what it sent the motor (the PC's time it was read, command, enable, the
    board's own time in s)."""

    def __init__(self, binary: Path, rig_path: Path, onboard: bool = False):
        rig = load_rig(rig_path)
        self.plant = RealTimePlant(rig.plant, rig.command)
        self.commands: list[tuple[float, float, bool, float]] = []
        self.proc = subprocess.Popen([str(binary), *(["--onboard"] if onboard else [])], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)
        line = self.proc.stderr.readline()
        found = re.search(r"listening on (udp:\S+)", line)
        assert found, line
        self.link = found.group(1)
        self._closing = False
        self._serving = threading.Thread(target=self._serve, daemon=True)
        self._serving.start()

    def _serve(self) -> None:
        try:
            self._answer()
        except (BrokenPipeError, ValueError):  # the board closed while a reading was answered
            if not self._closing:
                raise

    def _answer(self) -> None:
        for line in self.proc.stdout:
            now = time.monotonic()
            if line.startswith("R"):
                x, theta, flags = self.plant.counts(now)
                self.proc.stdin.write(f"{x} {theta} {flags}\n")
                self.proc.stdin.flush()
            elif line.startswith("M"):
                _, value, enable, micros = line.split()
                self.plant.drive(float(value), enable == "1", now)
                self.commands.append((now, float(value), enable == "1", int(micros) * 1e-6))

    def __enter__(self) -> FirmwareRig:
        return self

    def __exit__(self, *exc) -> None:
        self._closing = True
        self.proc.stdin.close()
        self.proc.terminate()
        self.proc.wait(10)
