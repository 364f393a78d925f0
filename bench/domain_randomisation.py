"""Does domain randomisation make the learned controller hold up on plants that are not its model?

Trains improved DDPG with the fast preset on N seeds twice: on the nominal plant, and with each training
episode's plant drawn from the grid's ranges (``--randomize``, the success check and the validation suite
nominal). Both keep their best policy on the validation suite, with the same patience. Then runs every
seed's policy, and PID, LQR (from upright) and energy-LQR, over the grid (pole mass 0.5x-2x, cart
friction 0-6x, obs_noise 0-0.02, action_delay 0-2 steps; 10 s from hanging) and over the report's two 2-D
grids, and prints the fraction held: per agent the median over seeds with its bootstrap interval, and
P(a randomised seed holds more of the grid than a nominal one).

    python bench/domain_randomisation.py [--seeds 5] [--out bench-runs/randomisation] [--patience 4]

Training goes through the sweep, so a second call reuses finished runs. On 2 cores, 5 seeds each: about 25
minutes with patience 4, 30 with patience 10. Writes ``OUT/held.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from invpend.experiments import train_config
from invpend.reproduce import RANDOMISATION, ROBUSTNESS_GRIDS
from invpend.robustness import parse_axis, robustness_map
from invpend.stats import interval, probability_of_improvement
from invpend.sweep import Job, run_sweep

GRIDS = {
    "all four": ("pole_mass=0.5x:2x:6", "cart_friction=0:6x:6", "obs_noise=0:0.02:5", "action_delay=0:2:3"),
    **{name: tuple(a.format(n=12) for a in axes) for name, axes in ROBUSTNESS_GRIDS.items()},
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default="bench-runs/randomisation")
    ap.add_argument("--patience", type=int, default=4, help="evaluations after the first success (every 5 episodes)")
    ap.add_argument("--max-episodes", type=int, default=200)
    ap.add_argument("--workers", type=int)
    ap.add_argument("--randomize", action="append", metavar="NAME=LO:HI",
                    help="the randomised agent's ranges (repeatable; default: the report's)")
    ap.add_argument("--past-commands", type=int, default=0,
                    help="both agents observe their own last K commands (default 0)")
    ap.add_argument("--nominal-past-commands", type=int,
                    help="the nominal agent's K, if it differs from --past-commands")
    ap.add_argument("--validate-on", default="nominal", choices=("nominal", "randomised"),
                    help="where the randomised agent's validation suite runs (default nominal)")
    args = ap.parse_args()
    out = Path(args.out)
    base = train_config("improved-ddpg", "fast", args.max_episodes).replace(patience=args.patience)

    def observing(k):
        return base.replace(agent_config=base.agent_config.replace(past_commands=k))

    nominal_k = args.past_commands if args.nominal_past_commands is None else args.nominal_past_commands
    cells = {"nominal": observing(nominal_k),
             "randomised": observing(args.past_commands).replace(
        randomize=tuple(args.randomize or RANDOMISATION), validate_on=args.validate_on)}
    jobs = [Job(cell, (("randomize", cfg.randomize),), s, cfg.replace(seed=s))
            for cell, cfg in cells.items() for s in range(args.seeds)]
    sweep = run_sweep(jobs, out / "runs", workers=args.workers,
                      on_done=lambda job, row: print(f"  {job.cell} seed {job.seed}: {row.get('status')}", flush=True))
    policies = {cell: {s: r.out for s, r in sweep.cell(cell).items() if (r.out / "policy.npz").is_file()}
                for cell in cells}
    results = {}
    for grid, axes in GRIDS.items():
        parsed = [parse_axis(a) for a in axes]
        held = {name: robustness_map(name, parsed).held_fraction for name in ("pid", "lqr", "energy-lqr")}
        for cell, folders in policies.items():
            held[cell] = {s: robustness_map(f"policy:{folder}", parsed).held_fraction for s, folder in folders.items()}
        results[grid] = held
    (out / "held.json").write_text(json.dumps(results, indent=2))
    print(f"\nimproved DDPG, fast preset, best policy (patience {args.patience}), {args.seeds} seeds per agent; "
          "held fraction of each grid (10 s from hanging; PID and LQR from upright)\n")
    print("| grid | points | PID | LQR | energy-LQR | nominal agent: median [95% CI] | randomised agent | "
          "P(randomised holds more) |")
    print("| --- | ---: | ---: | ---: | ---: | --- | --- | --- |")
    for grid, held in results.items():
        points = int(np.prod([len(parse_axis(a).values) for a in GRIDS[grid]]))
        nominal, randomised = list(held["nominal"].values()), list(held["randomised"].values())
        n, r = interval(nominal, "median"), interval(randomised, "median")
        p = probability_of_improvement(randomised, nominal, lower_is_better=False)
        print(f"| {grid} | {points} | {held['pid']:.0%} | {held['lqr']:.0%} | {held['energy-lqr']:.0%} | "
              f"{n.value:.0%} [{n.low:.0%}-{n.high:.0%}] | {r.value:.0%} [{r.low:.0%}-{r.high:.0%}] | "
              f"{p.value:.2f} [{p.low:.2f}-{p.high:.2f}] |")
    for cell, folders in policies.items():
        print(f"{cell}: " + ", ".join(f"seed {s} {results['all four'][cell][s]:.0%}" for s in sorted(folders)))


if __name__ == "__main__":
    main()
