"""Careless inputs to ``invpend run`` and ``invpend emulate``: one line, exit code 2, before any link is opened."""

import pytest

from invpend.cli import main
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, write_rig


@pytest.fixture
def files(tmp_path):
    rig = tmp_path / "rig.toml"
    write_rig(rig, RigFile(PlantParams()))
    fast = tmp_path / "signal-10ms.csv"
    fast.write_text("t,command\n" + "".join(f"{k * 0.01:.2f},0.5\n" for k in range(100)))
    strong = tmp_path / "signal-strong.csv"
    strong.write_text("t,command\n" + "".join(f"{k * 0.02:.2f},20\n" for k in range(100)))
    return {"RIG": str(rig), "FAST": str(fast), "STRONG": str(strong), "LOG": str(tmp_path / "run.csv"),
            "DIR": str(tmp_path)}


RUN = ["run", "--rig", "RIG", "--link", "udp:127.0.0.1:9"]


@pytest.mark.parametrize(("argv", "needle"), [
    ([*RUN, "--log", "LOG"], "give --controller NAME or --play SIGNAL.csv"),
    ([*RUN, "--controller", "lqr", "--play", "FAST", "--log", "LOG"], "one of them"),
    ([*RUN, "--controller", "bogus", "--log", "LOG"], "unknown controller 'bogus'"),
    (["run", "--rig", "RIG", "--link", "tcp:1.2.3.4:5", "--controller", "lqr", "--log", "LOG"],
     "expected udp:HOST:PORT or serial:PORT@BAUD"),
    (["run", "--rig", "RIG", "--link", "udp:localhost:99999", "--controller", "lqr", "--log", "LOG"], "port from 1"),
    (["run", "--rig", "RIG", "--link", "serial:/dev/ttyX", "--controller", "lqr", "--log", "LOG"], "serial:PORT@BAUD"),
    ([*RUN, "--controller", "lqr", "--duration", "-1", "--log", "LOG"], "expected a positive number"),
    ([*RUN, "--controller", "lqr", "--log", "DIR"], "it is a directory"),
    ([*RUN, "--controller", "lqr", "--log", "/nonexistent-dir/run.csv"], "does not exist"),
    ([*RUN, "--play", "FAST", "--log", "LOG"], "rows 10 ms apart; the rig's period is 20 ms"),
    ([*RUN, "--play", "STRONG", "--log", "LOG"], "beyond the rig's limit of 15 N"),
    ([*RUN, "--play", "/nonexistent.csv", "--log", "LOG"], "does not exist"),
    ([*RUN, "--controller", "lqr", "--log", "RIG"], "same file"),
    (["run", "--rig", "/nonexistent.toml", "--link", "udp:127.0.0.1:9", "--controller", "lqr", "--log", "LOG"],
     "/nonexistent.toml"),
    (["emulate", "--rig", "RIG", "--latency", "-1"], "--latency must be from 0 to 1 s"),
    (["emulate", "--rig", "RIG", "--drop", "1.5"], "--drop must be a share"),
    (["emulate", "--rig", "RIG", "--link", "serial:/dev/ttyS0@9600"], "expected udp:HOST:PORT or pty"),
    (["emulate", "--rig", "RIG", "--set", "cart_mass=-1"], "cart_mass must be positive"),
    (["emulate", "--rig", "RIG", "--engine", "bullet"], "invalid choice"),
])
def test_a_careless_run_or_emulation_is_refused_in_one_line(files, capsys, argv, needle):
    argv = [files.get(a, a) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert err.startswith("invpend: error:")
