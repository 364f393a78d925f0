"""How long ``invpend identify`` takes on the logs of issue 52's time goal, this tree beside another commit in one run:
a 25 s closed-loop log at 1 kHz (an LQR balancing the MuJoCo lab rig of ``tests/identify/test_closed_loop.py``, in
volts, the gain fitted, the cart weighed) and the first 20 s of the shared real log at 20 ms (PWM duty, the pole
weighed). Each fit is a fresh process pinned to one core with invpend's compilation cache off (a user's first
``invpend identify``), the two trees taking turns; reported per log: the median wall and CPU seconds of each and the
ratio of this tree's to the other's (the median of the turns' ratios, and their range), and how far the two fits'
parameters are apart against the other's 95 % intervals.

    python bench/identify_time.py --against f4bd33c [--repeats 3] [--log PATH_OF_THE_SHARED_LOG]

The other tree is a ``git worktree`` of the commit, run with this environment's packages (its ``src`` first on the
path), so that a ratio measures the code alone.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import harness
from real_logs import CLOSED, DUTY, FACTS, LOG, one_core

HERE = Path(__file__).resolve().parents[1]
LOGS = {"LQR balancing, 1 kHz, volts (25 s)": ["--command-unit", "V", "--command-limit", "5", "--set", "cart_mass=0.94",
                                               "--set", "track_limit=0.4", "--set", "theta_counts=4096", "--set",
                                               "x_resolution=2e-5"],
        "shared real log, 20 ms, duty (20 s)": [*DUTY, *[a for f in [*FACTS, "pole_mass=0.087"] for a in ("--set", f)]]}


def timed_fit(src: Path, log: Path, flags: list[str], out: Path) -> tuple[float, float, dict]:
    """(wall s, CPU s, the fit's JSON) of ``invpend identify`` from the tree at ``src`` on one core."""
    env = {**os.environ, "PYTHONPATH": str(src), "INVPEND_COMPILATION_CACHE": "off"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall, done = one_core(["-m", "invpend", "identify", str(log), *flags, "--out", str(out), "--json"], env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(done.stdout)


def apart(ours: dict, theirs: dict) -> str:
    """The largest distance between the two fits' values, in half-widths of the other's 95 % interval."""
    mine = {r["parameter"]: r["value"] for r in ours["parameters"]}
    worst = 0.0
    for r in theirs["parameters"]:
        lo, hi = r["low"], r["high"]
        if r["parameter"] in mine and lo is not None and hi is not None and hi > lo:
            worst = max(worst, abs(mine[r["parameter"]] - r["value"]) / ((hi - lo) / 2))
    return f"{worst:.2f}"


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--against", required=True, metavar="COMMIT", help="the commit to compare this tree with")
    ap.add_argument("--repeats", type=int, default=3, help="turns of each tree on each log")
    ap.add_argument("--log", type=Path, default=LOG, help="the shared real log (its first 20 s are fitted)")
    args = ap.parse_args()
    if not args.log.is_file():
        raise SystemExit(f"no log at {args.log}: give its path with --log")
    work = Path(tempfile.mkdtemp(prefix="identify-time-"))
    other = work / "other"
    subprocess.run(["git", "-C", str(HERE), "worktree", "add", "--detach", "-q", str(other), args.against], check=True)
    try:
        logs = [work / "lqr-1khz.csv", work / "shared-20s.csv"]
        env = {**os.environ, "PYTHONPATH": str(HERE / "src")}
        subprocess.run([sys.executable, "-c", CLOSED, "lqr", str(HERE / "tests"), str(logs[0])], env=env, check=True)
        rows = args.log.read_text().splitlines()
        logs[1].write_text("\n".join(rows[: 1 + int(round(20.0 / 0.02))]) + "\n")
        trees = {"this tree": HERE / "src", args.against: other / "src"}
        from invpend.host.provenance import record

        print(f"`invpend identify`, one core of {record()['cpus']} ({record()['cpu']}), compilation cache off, "
              f"{args.repeats} turns each\n")
        print(harness.head("log", "tree", "wall s (median):", "CPU s (median):", "wall ratio (range)",
                           "apart (half-intervals)"))
        for (label, flags), log in zip(LOGS.items(), logs, strict=True):
            runs: dict[str, list] = {name: [] for name in trees}
            for turn in range(args.repeats):
                for name, src in trees.items():
                    runs[name].append(timed_fit(src, log, flags, work / f"{turn}-{len(runs[name])}.toml"))
            ratios = [a[0] / b[0] for a, b in zip(runs["this tree"], runs[args.against], strict=True)]
            for name, done in runs.items():
                ratio = (f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"
                         if name == "this tree" else "1")
                distance = apart(done[-1][2], runs[args.against][-1][2]) if name == "this tree" else "0"
                print(harness.row(label, name, f"{statistics.median(w for w, _, _ in done):.1f}",
                                  f"{statistics.median(c for _, c, _ in done):.1f}", ratio, distance))
    finally:
        subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(other)], check=False)


if __name__ == "__main__":
    main()
