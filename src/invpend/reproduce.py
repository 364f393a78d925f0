"""``invpend reproduce``: train everything the paper's comparison needs, run every controller in both
experiments, and write the report."""

from __future__ import annotations

import time
from pathlib import Path

from invpend import report
from invpend.agents.ddpg import AGENTS
from invpend.experiments import ABLATION, agent_runs, classical_runs, train_config, train_group
from invpend.results import Plan

__all__ = ["Plan", "reproduce"]


def reproduce(out: Path, plan: Plan, log=print) -> dict:
    """Train both agents with both presets and the ablation (reusing finished runs, resuming unfinished
    ones), run every controller in both experiments, and write the report into ``out``.

    :return: the figures and tables written (:func:`invpend.report.build`)
    """
    t0 = time.perf_counter()
    out = Path(out)
    runs_dir = out / "runs"
    training = {}
    for preset, budget in (("paper", plan.paper_episodes), ("fast", plan.fast_episodes)):
        for agent in AGENTS:
            log(f"training {agent}, {preset} preset, seeds {plan.seeds}, at most {budget} episodes")
            training[(agent, preset)] = train_group(train_config(agent, preset, budget), plan.seeds,
                                                    runs_dir / f"{agent}-{preset}")
    ablation_results = {}
    for variant, switches in ABLATION.items():
        if not switches:
            ablation_results[variant] = training[("improved-ddpg", "fast")]
            continue
        name = "improved-ddpg-fast-" + "-".join(f"no-{k}" for k in switches)
        log(f"training the ablation: {variant}")
        ablation_results[variant] = train_group(train_config("improved-ddpg", "fast", plan.fast_episodes, **switches),
                                                plan.seeds, runs_dir / name)
    log("running the experiments")
    all_runs = [agent_runs(agent, training[(agent, "fast")]) for agent in AGENTS] + classical_runs()
    ablation = {variant: (results, agent_runs(variant, results)) for variant, results in ablation_results.items()}
    wall = time.perf_counter() - t0
    written = report.build(out, training, ablation, all_runs, plan, wall)
    log(f"report written to {out / 'report.html'} and {out / 'report.md'} in {wall / 60:.1f} min")
    return written
