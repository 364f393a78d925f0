"""The real-time loop's timing over UDP loopback to the emulator: ``invpend run`` against ``invpend emulate`` on the
paper's plant at 50 Hz, 200 Hz and 1 kHz, with energy-lqr and (at the policy's own 20 ms) a trained policy.

    python bench/rig_link.py [--seconds 10] [--policy RUN_DIR]

Reported per rate: the period's start error (how late the loop woke after its deadline) and the round trip (the
sample's request to its reading), p50/p99/max, each also as a share of the period, and the rows lost. The emulator
runs in a process of its own, as a rig would on its own hardware; both share this machine's two cores, so the
figures are an upper bound of what a dedicated PC and rig give. Without ``--policy`` the fast preset's improved DDPG
is trained first (about half a minute) and its policy used.

Beside each rate, the floor: the same deadline loop alone (the sleep, then the spin to the deadline), with no link
and no controller, run in the same minute, which says how much of the start error is this machine's scheduler (a
shared virtual machine's wake-ups come late by milliseconds at times).

Goal (issue 50): the start error's p99 at most 10 % of the period at 200 Hz and below; 1 kHz reported as it is.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from invpend.deploy.loop import _sleep_until
from invpend.deploy.session import run
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, load_rig, write_rig


def emulated_run(rig: Path, controller: str, seconds: float, log: Path) -> dict:
    proc = subprocess.Popen([sys.executable, "-m", "invpend", "emulate", "--rig", str(rig), "--link",
                             "udp:127.0.0.1:0"], stdout=subprocess.PIPE, text=True)
    try:
        link = re.search(r" on (\S+) \(", proc.stdout.readline()).group(1)
        return run(load_rig(rig), link, seconds, log, controller).summary()
    finally:
        proc.terminate()
        proc.wait(10)


def floor(period: float, seconds: float) -> np.ndarray:
    """The start errors of the bare deadline loop, in ms."""
    t0 = time.monotonic() + period
    errors = []
    for k in range(int(round(seconds / period))):
        _sleep_until(t0 + k * period)
        errors.append(time.monotonic() - (t0 + k * period))
    return np.array(errors) * 1000


def trained_policy(folder: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from learning_setups import SETUPS

    from invpend.runs.runner import train

    return train(SETUPS["nominal"].config(), folder / "policy-run").out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="each run's length (default 10)")
    ap.add_argument("--policy", type=Path, help="a run folder whose policy runs at 50 Hz (default: train one)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        policy = args.policy or trained_policy(folder)
        print("| rate | controller | start error p50 / p99 / max, ms | p99 / period | round trip p50 / p99 / max, ms "
              "| rows | lost | balanced | ended |")
        print("|---|---|---|---|---|---|---|---|---|")
        for period in (0.02, 0.005, 0.001):
            rig = folder / f"rig-{period}.toml"
            write_rig(rig, RigFile(PlantParams(control_period=period)))
            controllers = ["energy-lqr"] + ([f"policy:{policy}"] if period == 0.02 else [])
            e = floor(period, args.seconds)
            print(f"| {1 / period:g} Hz | (the bare deadline loop) | {np.percentile(e, 50):.3f} / "
                  f"{np.percentile(e, 99):.3f} / {e.max():.2f} | {np.percentile(e, 99) / (1000 * period):.1%} | | | | |"
                  " |", flush=True)
            for controller in controllers:
                s = emulated_run(rig, controller, args.seconds, folder / "run.csv")
                e, r = s["start_error"], s["round_trip"]
                name = "policy (improved DDPG, fast)" if controller.startswith("policy:") else controller
                print(f"| {1 / period:g} Hz | {name} | {e['p50_ms']:.3f} / {e['p99_ms']:.3f} / {e['max_ms']:.2f} | "
                      f"{e['p99_ms'] / (1000 * period):.1%} | {r['p50_ms']:.3f} / {r['p99_ms']:.3f} / "
                      f"{r['max_ms']:.2f} | {s['rows']} | {s['lost']} | {'yes' if s['balanced'] else 'no'} | "
                      f"{s['ended']} |",
                      flush=True)


if __name__ == "__main__":
    main()
