"""The real-time loop's timing over UDP loopback to the emulator: ``invpend run`` against ``invpend emulate`` on the
paper's plant at 50 Hz, 200 Hz and 1 kHz, with energy-lqr and (at the policy's own 20 ms) a trained policy.

    python bench/rig_link.py [--seconds 10] [--repeats 3] [--policy RUN_DIR]

Reported per rate: the period's start error (how late the loop woke after its deadline) and the round trip (the
sample's request to its reading), p50/p99/max, each also as a share of the period, and the rows lost. The emulator
runs in a process of its own, as a rig would on its own hardware; both share this machine's two cores, so the
figures are an upper bound of what a dedicated PC and rig give. Without ``--policy`` the fast preset's improved DDPG
is trained first (about half a minute) and its policy used.

Beside each rate, the floor: the same deadline loop alone (the sleep, then the spin to the deadline), with no link
and no controller, run in the same minute, which says how much of the start error is this machine's scheduler (a
shared virtual machine's wake-ups come late by milliseconds at times). Each row is repeated ``--repeats`` times, the
rows interleaved so that the machine's moments fall on all alike; the figures are the medians over the repeats, with
the range of the p99 beside them.

The loop asks for real-time scheduling (SCHED_FIFO) as ``invpend run`` does (the emulator, whose physics keeps a
core busy, runs as the scheduler gives it); ``--no-realtime`` measures without it.

Goal (issue 50): the start error's p99 at most 10 % of the period at 200 Hz and below; 1 kHz reported as it is.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness
import numpy as np

from invpend.deploy.loop import _sleep_until, real_time
from invpend.deploy.session import run
from invpend.rig.params import PlantParams
from invpend.rig.rigfile import RigFile, load_rig, write_rig


def emulated_run(rig: Path, controller: str, seconds: float, log: Path, realtime: bool) -> dict:
    proc = subprocess.Popen([sys.executable, "-m", "invpend", "emulate", "--rig", str(rig), "--link",
                             "udp:127.0.0.1:0"], stdout=subprocess.PIPE, text=True)
    try:
        link = re.search(r" on (\S+) \(", proc.stdout.readline()).group(1)
        return run(load_rig(rig), link, seconds, log, controller, realtime=realtime).summary()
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
    ap = harness.parser(__doc__)
    ap.add_argument("--seconds", type=float, default=10.0, help="each run's length (default 10)")
    ap.add_argument("--repeats", type=int, default=3, help="each row's runs (default 3)")
    ap.add_argument("--policy", type=Path, help="a run folder whose policy runs at 50 Hz (default: train one)")
    ap.add_argument("--no-realtime", action="store_true", help="measure without asking for SCHED_FIFO (as "
                    "invpend run --no-realtime; the emulator likewise)")
    args = ap.parse_args()
    with real_time(not args.no_realtime) as refused:  # the bare loop's; each run asks for its own
        pass
    print(f"scheduling: {'as the scheduler gives it' if args.no_realtime else refused or 'SCHED_FIFO'}\n")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        policy = args.policy or trained_policy(folder)
        print(harness.head("rate", "controller", "start error p50 / p99 / max, ms (median)", "p99 range, ms",
                           "p99 / period", "round trip p50 / p99, ms", "rows lost", "balanced", "runs to their end"))
        for period in (0.02, 0.005, 0.001):
            rig = folder / f"rig-{period}.toml"
            write_rig(rig, RigFile(PlantParams(control_period=period)))
            rows: dict[str, list] = {"(the bare deadline loop)": [], "energy-lqr": []}
            if period == 0.02:
                rows[f"policy:{policy}"] = []
            for _ in range(args.repeats):
                for controller, runs in rows.items():
                    if controller.startswith("("):
                        with real_time(not args.no_realtime):
                            e = floor(period, args.seconds)
                        runs.append({"start_error": {"p50_ms": np.percentile(e, 50), "p99_ms": np.percentile(e, 99),
                                                     "max_ms": e.max()}})
                    else:
                        runs.append(emulated_run(rig, controller, args.seconds, folder / "run.csv",
                                                 not args.no_realtime))
            for controller, runs in rows.items():
                name = "policy (improved DDPG, fast)" if controller.startswith("policy:") else controller
                print(f"| {1 / period:g} Hz | {name} | " + _row(runs, period) + " |", flush=True)


def _row(runs: list[dict], period: float) -> str:
    def median(key: str, field: str) -> float:
        return float(np.median([r[key][field] for r in runs]))

    p99 = [r["start_error"]["p99_ms"] for r in runs]
    cells = [f"{median('start_error', 'p50_ms'):.3f} / {median('start_error', 'p99_ms'):.3f} / "
             f"{median('start_error', 'max_ms'):.2f}", f"{min(p99):.3f}-{max(p99):.3f}",
             f"{median('start_error', 'p99_ms') / (1000 * period):.1%}"]
    if "round_trip" not in runs[0]:
        return " | ".join(cells + ["", "", "", ""])
    cells += [f"{median('round_trip', 'p50_ms'):.3f} / {median('round_trip', 'p99_ms'):.3f}",
              f"{sum(r['lost'] for r in runs)} of {sum(r['rows'] for r in runs)}",
              f"{sum(r['balanced'] for r in runs)} of {len(runs)}",
              f"{sum(r['ended'] == 'duration' for r in runs)} of {len(runs)}"]
    return " | ".join(cells)

if __name__ == "__main__":
    main()
