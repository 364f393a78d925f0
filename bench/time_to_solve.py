"""Wall time to the first behavioural success, and where it goes: the same training runs (``invpend train``, one
process each, one XLA thread) once one at a time and once two at a time on two cores, in one invocation.

    python bench/time_to_solve.py [--agent improved-ddpg] [--preset efficient] [--seeds 0,1] [--cache] [--one-core]

For each run: the process's wall time, the run's own clock at its success, and that clock split into the start
(set-up, tracing and compilation: the first episode's end less its steps at the later episodes' rate) and the
steps (environment steps with their updates, the success checks and the files between episodes). Reported: the
medians over the seeds, alone and side by side, and their ratio. The runs' numbers must not depend on
company: the script checks that each seed's ``progress.csv`` agrees, alone and side by side, but for the wall
times. With ``--cache`` every run reads JAX's persistent compilation cache, filled by a first round beforehand.
With ``--one-core`` each run is pinned to one core of its own: unpinned, a run computes on one thread but XLA
compiles its programs on every core the process may use. XLA also partitions some loops by that count, so a
pinned run's numbers can differ from an unpinned one's (the check compares pinned with pinned).
"""

from __future__ import annotations

import csv
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import harness
from compile_cache import WALL, cache_environment, train_to_success  # this folder's: the same runs


def start(agent: str, preset: str, seed: int, out: Path, cache: Path | None, max_episodes: int,
          cpu: int | None) -> tuple:
    cmd = train_to_success(agent, preset, seed, out, max_episodes)
    # pinned, the process has one core for everything, XLA's compilation included, which unpinned uses every core
    pin = None if cpu is None else (lambda: os.sched_setaffinity(0, {cpu}))
    return (subprocess.Popen(cmd, env=cache_environment(cache), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             preexec_fn=pin), time.perf_counter())


def finish(process, started: float, out: Path) -> dict:
    _, err = process.communicate()
    wall = time.perf_counter() - started
    if process.returncode != 0:
        raise SystemExit(f"{out}: invpend train exited {process.returncode}: {err.decode()[-500:]}")
    with open(out / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    solved = next((i for i, row in enumerate(rows) if row["success"] == "1"), None)
    if solved is None:
        raise SystemExit(f"{out}: no success within {len(rows)} episodes; raise --max-episodes")
    first_wall, first_steps = float(rows[0][WALL]), int(rows[0]["steps"])
    success_wall, success_steps = float(rows[solved][WALL]), int(rows[solved]["steps"])
    rate = (success_steps - first_steps) / (success_wall - first_wall) if solved else float("nan")
    return {"process": wall, "success": success_wall, "episodes": solved + 1, "steps": success_steps,
            "rate": rate, "start": first_wall - first_steps / rate if solved else float("nan"),
            "numbers": [{k: v for k, v in row.items() if k != WALL} for row in rows]}


def run_all(args, seeds: list[int], folder: Path, together: int, cache: Path | None) -> dict[int, dict]:
    """Every seed's run, ``together`` processes at a time."""
    results, cpus = {}, sorted(os.sched_getaffinity(0))
    for i in range(0, len(seeds), together):
        group = seeds[i:i + together]
        running = {s: (folder / f"seed-{s}", *start(args.agent, args.preset, s, folder / f"seed-{s}", cache,
                                                    args.max_episodes, cpus[j % len(cpus)] if args.one_core else None))
                   for j, s in enumerate(group)}
        for s, (out, process, started) in running.items():
            results[s] = finish(process, started, out)
    return results


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--agent", default="improved-ddpg")
    ap.add_argument("--preset", default="efficient")
    ap.add_argument("--seeds", default="0,1", help="comma-separated; an even number pairs them side by side")
    ap.add_argument("--cache", action="store_true", help="a filled JAX compilation cache for every run")
    ap.add_argument("--max-episodes", type=int, default=60)
    ap.add_argument("--one-core", action="store_true",
                    help="pin each run to one core of its own (unpinned, XLA compiles on every core it may use)")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache" if args.cache else None
        if cache is not None:
            run_all(args, seeds[:1], Path(tmp) / "fill", 1, cache)
        alone = run_all(args, seeds, Path(tmp) / "alone", 1, cache)
        paired = run_all(args, seeds, Path(tmp) / "paired", 2, cache)
    for s in seeds:
        if alone[s]["numbers"] != paired[s]["numbers"]:
            raise SystemExit(f"seed {s}: the run's numbers differ alone and side by side")
    cached = "a filled compilation cache" if args.cache else "no compilation cache"
    cached += ", each run pinned to one core" if args.one_core else ", unpinned"
    episodes = statistics.median(alone[s]["episodes"] for s in seeds)
    steps = statistics.median(alone[s]["steps"] for s in seeds)
    print(f"\n{args.agent}, {args.preset} preset, seeds {args.seeds} (medians: {episodes} episodes, {steps:.0f} steps "
          f"to success), {cached}\n")
    print(harness.head("measure", "one at a time:", "two at a time:", "ratio:"))
    for key, label, unit in (("process", "process wall time", "s"), ("success", "run's clock at success", "s"),
                             ("start", "of which the start (set-up, compilation)", "s"),
                             ("rate", "steps per second after the first episode", "")):
        a = statistics.median(alone[s][key] for s in seeds)
        p = statistics.median(paired[s][key] for s in seeds)
        print(f"| {label} | {a:.1f}{unit} | {p:.1f}{unit} | {p / a:.2f} |")
    for label, runs in (("one at a time", alone), ("two at a time", paired)):
        print(f"\nclock at success, {label}, per seed: " + " ".join(f"{runs[s]['success']:.1f}" for s in seeds)
              + "; episodes: " + " ".join(str(runs[s]["episodes"]) for s in seeds))


if __name__ == "__main__":
    main()
