"""Does domain randomisation make the learned controller hold up on plants that are not its model?

Trains improved DDPG with the fast preset on N seeds twice: on the nominal plant, and as the report's
randomised agent: each training episode's plant drawn from the grid's ranges (``--randomize``), observing
its last 2 commands (``--past-commands``), validated on the nominal plant and 8 drawn ones
(``--validate-on randomised``); its success check stays nominal. Both keep their best policy on their
validation suite, with the same patience. Then runs every seed's policy, and PID, LQR (from upright) and
energy-LQR, over the grid (pole mass 0.5x-2x, cart friction 0-6x, obs_noise 0-0.02, action_delay 0-2
steps; 10 s from hanging) and over the report's two 2-D grids, and prints the fraction held: per agent the
median over seeds with its bootstrap interval, and P(a randomised seed holds more of the grid than a
nominal one); then how steadily each holds at the grid's largest delay.

    python bench/domain_randomisation.py [--seeds 5] [--out bench-runs/randomisation] [--patience 4]
        [--past-commands K] [--nominal-past-commands K] [--validate-on nominal|randomised]

Training goes through the sweep, so a second call reuses finished runs. On 2 cores, 5 seeds each: about 25
minutes with patience 4, 30 with patience 10. Writes ``OUT/held.json``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import harness
import numpy as np

from invpend.evaluation.robustness import parse_axis, robustness_map
from invpend.reproduction.experiments import train_config
from invpend.reproduction.reproduce import RANDOMISATION, RANDOMISED_PAST_COMMANDS, ROBUSTNESS_GRIDS
from invpend.reproduction.stats import interval, probability_of_improvement
from invpend.runs.sweep import Job, run_sweep

GRIDS = {
    "all four": ("pole_mass=0.5x:2x:6", "cart_friction=0:6x:6", "obs_noise=0:0.02:5", "action_delay=0:2:3"),
    **{name: tuple(a.format(n=12) for a in axes) for name, axes in ROBUSTNESS_GRIDS.items()},
}


def main():
    ap = harness.parser(__doc__)
    harness.add_seeds(ap, 5)
    harness.add_out(ap, "bench-runs/randomisation")
    ap.add_argument("--patience", type=int, default=4, help="evaluations after the first success (every 5 episodes)")
    ap.add_argument("--max-episodes", type=int, default=200)
    ap.add_argument("--workers", type=int)
    ap.add_argument("--randomize", action="append", metavar="NAME=LO:HI",
                    help="the randomised agent's ranges (repeatable; default: the report's)")
    ap.add_argument("--past-commands", type=int, default=RANDOMISED_PAST_COMMANDS,
                    help="the randomised agent observes its own last K commands (default: the report's, "
                    f"{RANDOMISED_PAST_COMMANDS})")
    ap.add_argument("--nominal-past-commands", type=int, default=0, help="the nominal agent's K (default 0)")
    ap.add_argument("--validate-on", default="randomised", choices=("nominal", "randomised"),
                    help="where the randomised agent's validation suite runs (default: the report's, randomised)")
    args = ap.parse_args()
    out = Path(args.out)
    base = train_config("improved-ddpg", "fast", args.max_episodes).replace(patience=args.patience)

    def observing(k):
        return base.replace(agent_config=base.agent_config.replace(past_commands=k))

    cells = {"nominal": observing(args.nominal_past_commands),
             "randomised": observing(args.past_commands).replace(randomize=tuple(args.randomize or RANDOMISATION),
                                                                 validate_on=args.validate_on)}
    jobs = [Job(cell, (("randomize", cfg.randomize),), s, cfg.replace(seed=s))
            for cell, cfg in cells.items() for s in harness.seeds(args)]
    sweep = run_sweep(jobs, out / "runs", workers=args.workers,
                      on_done=lambda job, row: print(f"  {job.cell} seed {job.seed}: {row.get('status')}", flush=True))
    policies = {cell: {s: r.out for s, r in sweep.cell(cell).items() if (r.out / "policy.npz").is_file()}
                for cell in cells}
    results, steadiness = {}, {}
    for grid, axes in GRIDS.items():
        parsed = [parse_axis(a) for a in axes]
        held = {name: robustness_map(name, parsed).held_fraction for name in ("pid", "lqr", "energy-lqr")}
        for cell, folders in policies.items():
            maps = {seed: robustness_map(f"policy:{folder}", parsed) for seed, folder in folders.items()}
            held[cell] = {seed: m.held_fraction for seed, m in maps.items()}
            if grid == "all four":
                steadiness[cell] = {seed: _steadiness(m) for seed, m in maps.items()}
        results[grid] = held
    (out / "held.json").write_text(json.dumps({**results, "steadiness at the largest delay": steadiness}, indent=2))
    print(f"\nimproved DDPG, fast preset, best policy (patience {args.patience}), {args.seeds} seeds per agent; "
          "held fraction of each grid (10 s from hanging; PID and LQR from upright)\n")
    print(harness.head("grid", "points:", "PID:", "LQR:", "energy-LQR:", "nominal agent: median [95% CI]",
                       "randomised agent", "P(randomised holds more)"))
    for grid, held in results.items():
        points = int(np.prod([len(parse_axis(a).values) for a in GRIDS[grid]]))
        p, n, r = _compare(held["randomised"], held["nominal"], lower_is_better=False)
        print(harness.row(grid, points, f"{held['pid']:.0%}", f"{held['lqr']:.0%}", f"{held['energy-lqr']:.0%}",
                          harness.estimate(n, ".0%"), harness.estimate(r, ".0%"), harness.estimate(p, ".2f")))
    for cell, folders in policies.items():
        print(f"{cell}: " + ", ".join(f"seed {s} {results['all four'][cell][s]:.0%}" for s in sorted(folders)))
    p, n, r = _compare(steadiness["randomised"], steadiness["nominal"], lower_is_better=True)
    print(f"\nat the largest delay of the four-way grid, median over its points of the settled max |theta| (rad, "
          f"pi where not held): nominal {harness.estimate(n, '.3f')}, randomised {harness.estimate(r, '.3f')}; "
          f"P(randomised steadier) = {harness.estimate(p, '.2f')}")
    for cell, values in steadiness.items():
        print(f"{cell}: " + ", ".join(f"seed {s} {v:.3f}" for s, v in sorted(values.items())))


def _steadiness(m) -> float:
    """Median, over the map's points at its largest delay, of the settled max |theta| (pi where not held)."""
    delay = np.array([p["action_delay"] for p in m.points])
    late = np.where(m.results["held"], m.results["settled_max_abs_theta"], math.pi)
    return float(np.median(late[delay == delay.max()]))


def _compare(better: dict, worse: dict, lower_is_better: bool):
    """(P(a seed of ``better`` beats one of ``worse``), the median of each with its interval)."""
    a, b = list(better.values()), list(worse.values())
    return (probability_of_improvement(a, b, lower_is_better=lower_is_better), interval(b, "median"),
            interval(a, "median"))


if __name__ == "__main__":
    main()
