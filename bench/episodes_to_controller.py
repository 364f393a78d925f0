"""Episodes to a controller: each agent with a preset, stopped at the first policy that holds the validation suite's
starts and pushes (``stop = "controller"``, :mod:`invpend.training.validation`), over many seeds; beside it the paper's
count, the first behavioural success from hanging, and how much of the suite that first success held.

    python bench/episodes_to_controller.py [--seeds 20] [--budget 100] [--agents ddpg,improved-ddpg,td3,sac]
        [--preset efficient] [--set agent_config.updates_per_step=2 ...] [--out bench-runs/controller]

Medians with 95 % bootstrap intervals (a seed without a controller counted at the budget: its true count is larger),
the share of seeds that reach one within the budget with its exact binomial interval, and the wall time (one core per
seed) of the median seed. Runs are kept in --out and reused.
"""

from __future__ import annotations

import json
from pathlib import Path

from invpend.host.xla import single_threaded  # light: no JAX yet

single_threaded()  # before JAX is imported

import harness  # noqa: E402
import numpy as np  # noqa: E402


def runs(agent: str, preset: str, seeds: list[int], budget: int, out: Path, values: dict) -> dict:
    from invpend.runs.config_file import resolve
    from invpend.runs.pool import train_seeds

    cfg = resolve(agent, preset, max_episodes=budget, checkpoint_every=50, stop="controller")
    cfg = _with(cfg, values)
    folder = out / f"{agent}-{preset}"
    results = train_seeds(cfg, seeds, folder, resume=folder.exists())
    record = {"controller": [], "first_success": [], "held_at_first_success": [], "wall_s": []}
    for s in seeds:
        r = results[s]
        first = next((row for row in r.rows if row["success"]), None)
        record["controller"].append(r.first_controller)
        record["first_success"].append(r.first_success)
        record["held_at_first_success"].append(None if first is None else first["eval_held"])
        end = r.first_controller or len(r.rows)
        record["wall_s"].append(r.rows[end - 1]["wall_s"] if r.rows else None)
    return record


def _with(cfg, values: dict):
    """``cfg`` with ``--set`` values: top-level fields, ``agent_config.NAME`` or ``plant.NAME``."""
    parts = {section: {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith(f"{section}.")}
             for section in ("agent_config", "plant")}
    top = {k: v for k, v in values.items() if "." not in k}
    changed = {section: getattr(cfg, section).replace(**given) for section, given in parts.items() if given}
    return cfg.replace(**changed, **top)



def summary(name: str, record: dict, budget: int) -> str:
    from invpend.reproduction.stats import censored, interval, share

    episodes = record["controller"]
    reached = sum(e is not None for e in episodes)
    med = interval(censored(episodes, budget), "median")
    part = share(reached, len(episodes))
    firsts = interval(censored(record["first_success"], budget), "median")
    held = [h for h in record["held_at_first_success"] if h is not None]
    order = np.argsort(censored(episodes, budget))
    wall = record["wall_s"][order[len(order) // 2]]
    return harness.row(name, f"{reached}/{len(episodes)} {harness.bounds(part)}", harness.estimate(med),
                       harness.estimate(firsts), f"{np.median(held) if held else float('nan'):.0f}", f"{wall:.1f}")


def main() -> None:
    ap = harness.parser(__doc__)
    harness.add_seeds(ap, 20)
    ap.add_argument("--budget", type=int, default=100, help="episodes a seed is given")
    harness.add_agents(ap, "ddpg,improved-ddpg,td3,sac")
    ap.add_argument("--preset", default="efficient")
    harness.add_settings(ap, "a configuration value on top of the preset (agent_config.NAME for the agent's, "
                         "plant.NAME for the plant's)")
    harness.add_out(ap, "bench-runs/controller")
    args = ap.parse_args()
    values = harness.settings(args.set)
    seeds = harness.seeds(args)
    from invpend.training.validation import EPISODES

    lines, record = [], {}
    for agent in harness.names(args.agents):
        record[agent] = runs(agent, args.preset, seeds, args.budget, args.out, values)
        lines.append(summary(agent, record[agent], args.budget))
    print(f"episodes to a controller (holds all {EPISODES} episodes of the suite), preset {args.preset}"
          f"{' with ' + ', '.join(args.set) if args.set else ''}, {len(seeds)} seeds, budget {args.budget}\n")
    print(harness.head("agent", "seeds reaching a controller [95% CI]:", "episodes to a controller, median [95% CI]:",
                       "first success, median [95% CI]:", "suite held at first success, median:",
                       "wall s, median seed:"))
    print("\n".join(lines))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "episodes_to_controller.json").write_text(json.dumps({"budget": args.budget, "set": args.set,
                                                                      "preset": args.preset, "runs": record}, indent=2))


if __name__ == "__main__":
    main()
