"""The real-time loop's timing over UDP loopback to the emulator: ``invpend run`` against ``invpend emulate`` on the
paper's plant at 50 Hz, 200 Hz and 1 kHz, with energy-lqr and (at the policy's own 20 ms) a trained policy.

    python bench/rig_link.py [--seconds 10] [--policy RUN_DIR]

Reported per rate: the period's start error (how late the loop woke after its deadline) and the round trip (the
sample's request to its reading), p50/p99/max, each also as a share of the period, and the rows lost. The emulator
runs in a process of its own, as a rig would on its own hardware; both share this machine's two cores, so the
figures are an upper bound of what a dedicated PC and rig give. Without ``--policy`` the fast preset's improved DDPG
is trained first (about half a minute) and its policy used.

Goal (issue 50): the start error's p99 at most 10 % of the period at 200 Hz and below; 1 kHz reported as it is.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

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
              "| rows | lost | balanced |")
        print("|---|---|---|---|---|---|---|---|")
        for period in (0.02, 0.005, 0.001):
            rig = folder / f"rig-{period}.toml"
            write_rig(rig, RigFile(PlantParams(control_period=period)))
            controllers = ["energy-lqr"] + ([f"policy:{policy}"] if period == 0.02 else [])
            for controller in controllers:
                s = emulated_run(rig, controller, args.seconds, folder / "run.csv")
                e, r = s["start_error"], s["round_trip"]
                name = "policy (improved DDPG, fast)" if controller.startswith("policy:") else controller
                print(f"| {1 / period:g} Hz | {name} | {e['p50_ms']:.3f} / {e['p99_ms']:.3f} / {e['max_ms']:.2f} | "
                      f"{e['p99_ms'] / (1000 * period):.1%} | {r['p50_ms']:.3f} / {r['p99_ms']:.3f} / "
                      f"{r['max_ms']:.2f} | {s['rows']} | {s['lost']} | {'yes' if s['balanced'] else 'no'} |",
                      flush=True)


if __name__ == "__main__":
    main()
