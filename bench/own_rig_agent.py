"""From an unknown rig to an agent that holds it: the way of ``bench/own_rig.py`` with a learnt controller at its end,
on rigs with rails of 0.8 to 1.5 m. Each rig of ``tests/identify/test_identify.py``, on the rail given, is excited
and logged for 2 x 10 s in an engine, identified, written as a rig file, and each agent is trained on it as
``invpend train --rig RIG.toml --preset efficient`` does (behind the track guard, kept in the policy; stopped at the
first policy that holds the validation suite on the fitted plant and on 8 plants drawn from the fit's intervals).
Each seed's kept policy is then judged on the *true* rig: the suite's 32 starts and pushes in invpend, and 30 s from
hanging in invpend and in MuJoCo.

    python bench/own_rig_agent.py [--rigs heavy-cart:1.5,light:1.0,light:0.8] [--agents sac,improved-ddpg]
                                  [--seeds 4] [--max-episodes 150] [--goal 100] [--engine mujoco] [--out DIR]

A rig is NAME:RAIL, the rail's whole length in m (its half, ``track_limit``, replaces the rig's own). The policy
sees what the rig file says the rig gives (its encoders; the velocities estimated from them), as a controller on the
rig would. Medians with 95 % bootstrap intervals (a seed without a controller counted at the budget), the share of
seeds within ``--goal`` episodes with its exact binomial interval. Rig files and runs are kept in --out and reused.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from invpend.host.xla import single_threaded  # noqa: E402  (light: no JAX yet)

single_threaded()  # before JAX is imported

import harness  # noqa: E402
from own_rig import identified  # noqa: E402
from test_identify import RIGS, _holds  # noqa: E402  (own_rig puts the tests on the path)

FACT_NAMES = ("track_limit", "theta_counts", "x_resolution")
"""What the user gives with ``--set``: the rail and the encoders."""


def rig_path(name: str, rail: float, engine: str, out: Path):
    """The rig file of the rig ``name`` on a rail of ``rail`` m, identified from its logs in ``engine`` (reused when
    written before), and the true rig."""
    from invpend.identify.report import rig_file
    from invpend.rig.params import PlantParams
    from invpend.rig.rigfile import write_rig

    true = PlantParams(**(RIGS[name] | {"track_limit": rail / 2}))
    path = out / f"{name}-{rail:g}m" / "rig.toml"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        fit, seconds, _ = identified(true, engine)
        write_rig(path, rig_file(fit, f"{name} on {rail:g} m in {engine}, 2 x 10 s", FACT_NAMES))
        errors = ", ".join(f"{k} {100 * (fit.values[k] / getattr(true, k) - 1):+.1f} %"
                           for k in ("cart_mass", "pole_mass", "pole_half_length"))
        print(f"{name} on {rail:g} m: {seconds:g} s of {engine} log, fit {errors}, in "
              f"{time.perf_counter() - start:.0f} s", flush=True)
    return path, true


def runs(agent: str, path: Path, true, seeds: list[int], budget: int, engine: str) -> list[dict]:
    """Each seed's episodes to a controller of the fitted rig and its kept policy's verdicts on the true rig."""
    from invpend.controllers.registry import make_controller
    from invpend.runs.config_file import resolve
    from invpend.runs.pool import train_seeds
    from invpend.training.validation import judge

    cfg = resolve(agent, "efficient", rig=path, max_episodes=budget, checkpoint_every=50, stop="controller")
    folder = path.parent / agent
    results = train_seeds(cfg, seeds, folder, resume=folder.exists())
    rows = []
    for s in seeds:
        r, seed_dir = results[s], folder / f"seed-{s}"
        policy = make_controller(f"policy:{seed_dir}", cfg.plant)
        suite = judge(policy, true)
        hanging = {e: _holds(policy, true, e) for e in ("invpend", engine)}
        rows.append({"seed": s, "controller": r.first_controller, "first_success": r.first_success,
                     "true_suite_held": int(suite.held.sum()), "suite_episodes": len(suite.held),
                     "held_from_hanging": {e: bool(ok and reach <= true.track_limit)
                                           for e, (ok, reach) in hanging.items()},
                     "reach": {e: reach / true.track_limit for e, (_, reach) in hanging.items()},
                     "wall_s": r.rows[-1]["wall_s"] if r.rows else None})
    return rows


def summary(rig: str, agent: str, rows: list[dict], budget: int, goal: int, engine: str) -> str:
    from invpend.reproduction.stats import censored, interval, share

    episodes = [r["controller"] for r in rows]
    within = sum(e is not None and e <= goal for e in episodes)
    part = share(within, len(rows))
    med = interval(censored(episodes, budget), "median")
    suite = sorted(r["true_suite_held"] for r in rows)
    held = sum(r["held_from_hanging"][engine] for r in rows)
    listed = " ".join(str(e) if e is not None else f">{budget}" for e in episodes)
    return harness.row(rig, agent, f"{within}/{len(rows)} {harness.bounds(part)}",
                       f"{harness.estimate(med)} ({listed})", f"{suite[0]}–{suite[-1]} of {rows[0]['suite_episodes']}",
                       f"{held}/{len(rows)}")


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--rigs", default="heavy-cart:1.5,light:1.0,light:0.8",
                        help="NAME:RAIL, comma-separated: a rig of tests/identify/test_identify.py on a rail of RAIL m")
    parser.add_argument("--engine", default="mujoco", choices=("invpend", "mujoco"),
                        help="the engine that plays the rig for its logs and for the last check")
    harness.add_agents(parser, "sac,improved-ddpg")
    harness.add_seeds(parser, 4)
    parser.add_argument("--max-episodes", type=int, default=150)
    parser.add_argument("--goal", type=int, default=100, help="the episodes a controller should come within")
    harness.add_out(parser, "bench-runs/own-rig-agent")
    args = parser.parse_args()
    seeds = harness.seeds(args)
    lines, record = [], []
    for spec in args.rigs.split(","):
        name, rail = spec.split(":")
        path, true = rig_path(name, float(rail), args.engine, args.out)
        for agent in harness.names(args.agents):
            start = time.perf_counter()
            rows = runs(agent, path, true, seeds, args.max_episodes, args.engine)
            record.append({"rig": spec, "agent": agent, "rows": rows, "wall_s": time.perf_counter() - start})
            lines.append(summary(f"{name}, {rail} m", agent, rows, args.max_episodes, args.goal, args.engine))
            print(lines[-1], flush=True)
    print(f"\n`invpend train --rig rig.toml --preset efficient`, {len(seeds)} seeds, at most {args.max_episodes} "
          f"episodes; true rigs played in {args.engine}\n")
    print(harness.head("rig", "agent", f"controller within {args.goal} episodes [95% CI]:",
                       "episodes to a controller, median [95% CI] (each seed):", "suite held on the true rig:",
                       f"held 30 s from hanging, {args.engine}:"))
    print("\n".join(lines))
    (args.out / "results.json").write_text(json.dumps({"max_episodes": args.max_episodes, "engine": args.engine,
                                                       "runs": record}, indent=1))


if __name__ == "__main__":
    main()
