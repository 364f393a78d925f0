"""What JAX's persistent compilation cache saves a training run: the same run (improved DDPG, fast preset, to
its first behavioural success) as a new process three times, side by side in one invocation: without the
cache, with an empty one (it is filled) and with the filled one. Reported: the process's wall time, the run's
own wall time at its first episode's end (start-up and compilation) and at its success, and the ratios.

    python bench/compile_cache.py [--agent improved-ddpg] [--preset fast] [--track-guard] [--seed 0] [--repeats 2]

The cache is JAX's own, switched on for a process by its environment (``JAX_COMPILATION_CACHE_DIR``); the
command line turns it on by default (:func:`invpend.host.xla.use_compilation_cache`), and
``INVPEND_COMPILATION_CACHE=off`` turns it off. The runs' numbers must not depend on it: the script checks that
the three ``progress.csv`` files agree but for their wall times.
"""

from __future__ import annotations

import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness

WALL = "wall_s"


def train_to_success(agent: str, preset: str, seed: int, out: Path, max_episodes: int,
                     flags: tuple[str, ...] = ()) -> list[str]:
    """The command of one ``invpend train`` run that stops at its first behavioural success, scoring no policy."""
    return [sys.executable, "-m", "invpend", "train", "--agent", agent, "--preset", preset, "--seed", str(seed),
            "--patience", "0", "--eval-every", "0", "--max-episodes", str(max_episodes), "--out", str(out), *flags]


def cache_environment(cache: Path | None) -> dict:
    """This process's environment with JAX's persistent compilation cache in ``cache`` for every program, or
    without any cache (None)."""
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["INVPEND_COMPILATION_CACHE"] = "off"
    if cache is not None:
        env |= {"JAX_COMPILATION_CACHE_DIR": str(cache), "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}
    return env


def run(agent: str, seed: int, out: Path, cache: Path | None, preset: str = "fast",
        flags: tuple[str, ...] = ()) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    subprocess.run(train_to_success(agent, preset, seed, out, 100, flags), env=cache_environment(cache), check=True,
                   capture_output=True)
    with open(out / "progress.csv") as f:
        return time.perf_counter() - start, list(csv.DictReader(f))


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--agent", default="improved-ddpg")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--track-guard", action="store_true", help="guard the track's ends in the training episodes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=2, help="rounds of the three runs (medians are reported)")
    args = ap.parse_args()
    kinds = ("no cache", "empty cache", "filled cache")
    times = {k: [] for k in kinds}
    with tempfile.TemporaryDirectory() as tmp:
        reference = None
        for r in range(args.repeats):
            cache = Path(tmp) / f"cache-{r}"
            for kind in kinds:
                out = Path(tmp) / f"run-{r}-{kind.replace(' ', '-')}"
                wall, rows = run(args.agent, args.seed, out, None if kind == "no cache" else cache, args.preset,
                                 ("--track-guard",) if args.track_guard else ())
                numbers = [{k: v for k, v in row.items() if k != WALL} for row in rows]
                if reference is None:
                    reference = numbers
                elif numbers != reference:
                    raise SystemExit(f"{kind}: the run's numbers differ from the first run's")
                success = next((float(row[WALL]) for row in rows if row["success"] == "1"), float("nan"))
                times[kind].append((wall, float(rows[0][WALL]), success))
        entries = sum(1 for _ in cache.iterdir())
    guard = ", track guarded" if args.track_guard else ""
    print(f"\n{args.agent}, {args.preset} preset{guard}, seed {args.seed}, {len(reference)} episodes to success; "
          f"medians of {args.repeats} rounds; the filled cache holds {entries} programs\n")
    print(harness.head("run", "process wall s:", "run's wall s at its first episode's end:", "at success:",
                       "process time against no cache:"))
    base = statistics.median(t[0] for t in times["no cache"])
    for kind in kinds:
        wall, first, success = (statistics.median(t[i] for t in times[kind]) for i in range(3))
        print(harness.row(kind, f"{wall:.1f}", f"{first:.1f}", f"{success:.1f}", f"{wall / base:.2f}"))


if __name__ == "__main__":
    main()
