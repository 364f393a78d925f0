"""The learning tests' budgets, measured: each test's run (``tests/learning_setups.py``) over many seeds, on
this machine's CPU and with XLA's instruction set capped (as another machine would compile it).

    python bench/learning_budgets.py [--seeds 10] [--isa native|AVX] [--setup NAME ...] [--out bench-runs/budgets]

For each run: the episode of the first behavioural success and of the first controller, the episode it stopped at,
and the validation suite's held count of the first-success and the kept policy. The summary gives the worst seed,
which with a margin is the test's budget. Runs are kept in --out and reused.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import harness

from invpend.host.xla import SINGLE_THREAD_XLA  # light: no JAX yet

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--isa", default="native", help="native, or XLA's cap: AVX, AVX2, SSE4_2")
    ap.add_argument("--setup", action="append", help="default: every setup")
    ap.add_argument("--max-episodes", type=int, default=300, help="a seed that needs more counts as unsolved")
    ap.add_argument("--out", type=Path, default=Path("bench-runs/budgets"))
    args = ap.parse_args()
    flags = SINGLE_THREAD_XLA if args.isa == "native" else f"--xla_cpu_max_isa={args.isa} {SINGLE_THREAD_XLA}"
    os.environ["XLA_FLAGS"] = flags  # before JAX is imported here or in the workers

    from learning_setups import SETUPS

    from invpend.runs.pool import train_seeds
    from invpend.runs.stopping import rank

    summary = {}
    for name in args.setup or list(SETUPS):
        setup = SETUPS[name]
        folder = args.out / args.isa / name
        seeds = list(range(args.seeds))
        results = train_seeds(setup.config(max_episodes=args.max_episodes), seeds, folder, resume=folder.exists())
        runs = []
        for s in seeds:
            r = results[s]
            scored = [row for row in r.rows if row.get("eval_held") is not None]
            first = next((row for row in r.rows if row["success"]), None)
            best = max(scored, key=rank, default=None)
            runs.append({"seed": s, "first_success": r.first_success, "first_controller": r.first_controller,
                         "stopped_at": len(r.rows),
                         "stopped_by": r.stopped_by, "first_held": first and first.get("eval_held"),
                         "best_held": best and best["eval_held"]})
        solved = [run["first_success"] for run in runs if run["first_success"] is not None]
        summary[name] = {"isa": args.isa, "runs": runs, "solved": f"{len(solved)}/{len(seeds)}",
                         "worst_first_success": max(solved, default=None),
                         "worst_stopped_at": max(run["stopped_at"] for run in runs), "budget": setup.budget}
        print(f"{name} ({args.isa}): first success {[run['first_success'] for run in runs]}, "
              f"first controller {[run['first_controller'] for run in runs]}, "
              f"stopped at {[run['stopped_at'] for run in runs]}, kept held {[run['best_held'] for run in runs]}; "
              f"worst {summary[name]['worst_first_success']}, budget {setup.budget}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"summary-{args.isa}.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
