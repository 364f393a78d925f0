"""An emulated rig in a process of its own, on loopback, for the tests of ``invpend run``."""

from __future__ import annotations

import re
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"
REAL_FIT = DATA / "sensorsini-fit.toml"
"""The shared real log's first 20 s fitted (``docs/guide/own-rig.md``'s command): a rig commanded in duty."""


def invpend(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "invpend", *args], capture_output=True, text=True, timeout=timeout)


@contextmanager
def emulated(rig: str | Path, *flags: str, link: str = "udp:127.0.0.1:0"):
    """``invpend emulate`` running; yields (the link a PC opens, the process)."""
    proc = subprocess.Popen([sys.executable, "-m", "invpend", "emulate", "--rig", str(rig), "--link", link, *flags],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        found = re.search(r" on (\S+) \(", line)
        assert found, line + proc.stderr.read()
        yield found.group(1), proc
    finally:
        proc.terminate()
        proc.wait(10)


def read_run(path: Path):
    import numpy as np

    return np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding=None)
