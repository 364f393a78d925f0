"""Agents on a rail of 0.8 m: the paper's plant with ``track_limit = 0.4``, trained with the efficient preset, and with
two changes meant for a short rail, alone and together: the rail-aware swing-up as the warm-up (``warmup =
"energy-lqr"``, which on a rail shorter than the paper's is :class:`invpend.controllers.lqr.RailSwingUp`, designed on
the nominal plant; one episode of its swing-ups with noise fills the pool first) and the reward's weight on x² at 25
(the paper's is 1 beside 5 on theta²), over seeds.

    python bench/short_rail.py [--agents improved-ddpg sac] [--seeds 0,1,2,3] [--max-episodes 300] [--out DIR]
                               [--rail 0.4]   # the rail's half-length in m: 0.6 for a rail of 1.2 m
    python bench/short_rail.py --out DIR --summary        # the table of runs already in DIR

For each run: the episode of the first behavioural success (the success check of every run: from hanging, held from
10 s on, the cart never past the rail; the median is over every seed, one without success counting as more than the
budget), and the kept policy simulated for 20 s from hanging under the paper's pulse
train on the same rail (held, and the cart's reach over the whole run as a share of the rail).
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import harness
import numpy as np

RAIL = 0.4
"""The rail's half-length in m: a rail of 0.8 m."""
VARIANTS = {"efficient": "", "warm-up": 'warmup = "energy-lqr"\n', "x-weight": "[task]\nx_weight = 25.0\n",
            "both": 'warmup = "energy-lqr"\n[task]\nx_weight = 25.0\n'}
"""The runs compared: what a config file adds to the efficient preset beside ``[plant] track_limit``."""


AGENTS = ("ddpg", "improved-ddpg", "td3", "sac")


def folder_of(out: Path, agent: str, variant: str) -> Path:
    return out / f"{agent}-{variant}"


def train(agent: str, variant: str, seeds: str, max_episodes: int, out: Path, rail: float = RAIL) -> Path:
    folder = folder_of(out, agent, variant)
    config = out / f"{variant}.toml"
    config.write_text(f"{VARIANTS[variant]}[plant]\ntrack_limit = {rail}\n")
    subprocess.run([sys.executable, "-m", "invpend", "train", "--agent", agent, "--preset", "efficient", "--config",
                    str(config), "--seeds", seeds, "--max-episodes", str(max_episodes), "--out", str(folder),
                    "--json"], check=True, capture_output=True)
    return folder


def first_success(seed_dir: Path) -> int | None:
    for row in csv.DictReader((seed_dir / "progress.csv").open()):
        if row["success"] == "1":
            return int(row["episode"])
    return None


def held_on_the_rail(seed_dir: Path, rail: float = RAIL) -> tuple[bool, float]:
    done = subprocess.run([sys.executable, "-m", "invpend", "simulate", "--controller", f"policy:{seed_dir}", "--set",
                           f"track_limit={rail}", "--scenario", "pulse", "--duration", "20", "--json"],
                          check=True, capture_output=True, text=True)
    m = json.loads(done.stdout)
    return bool(m["balanced"]) and not m["left_track"], float(m["run_max_abs_x"]) / rail


def summary(out: Path, rail: float = RAIL) -> None:
    print(harness.head("agent", "run", "seeds:", "succeeded:", "episodes to success (each seed)", "median:",
                       "kept policy held 20 s (pulses):", "reach / rail (held)"))
    for agent, variant in ((a, v) for a in AGENTS for v in VARIANTS):
        seeds = sorted(folder_of(out, agent, variant).glob("seed-*"), key=lambda p: int(p.name.split("-")[1]))
        if not seeds:
            continue
        firsts = [first_success(s) for s in seeds]
        episodes = [len(list(csv.DictReader((s / "progress.csv").open()))) for s in seeds]
        checks = [held_on_the_rail(s, rail) if f is not None else (False, float("nan")) for s, f in zip(seeds, firsts,
                                                                                                  strict=True)]
        got = [f for f in firsts if f is not None]
        cells = ", ".join(str(f) if f is not None else f">{n}" for f, n in zip(firsts, episodes, strict=True))
        # over every seed, one without success counting as more than the budget: defined while most succeed
        middle = np.median([f if f is not None else np.inf for f in firsts])
        median = f"{middle:.0f}" if np.isfinite(middle) else "-"
        reach = ", ".join(f"{r:.2f}" for ok, r in checks if ok)
        held = sum(ok for ok, _ in checks)
        print(f"| {agent} | {variant} | {len(seeds)} | {len(got)} | {cells} | {median} | {held} | {reach} |")


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--agents", nargs="+", default=["improved-ddpg", "sac"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--max-episodes", type=int, default=300)
    ap.add_argument("--out", type=Path, default=Path("short-rail"))
    ap.add_argument("--summary", action="store_true", help="only tabulate the runs already in --out")
    ap.add_argument("--rail", type=float, default=RAIL, help="the rail's half-length in m (track_limit)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.summary:
        for agent in args.agents:
            for variant in args.variants:
                train(agent, variant, args.seeds, args.max_episodes, args.out, args.rail)
    summary(args.out, args.rail)


if __name__ == "__main__":
    main()
