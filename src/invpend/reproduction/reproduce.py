"""``invpend reproduce``: train everything the paper's comparison needs through the sweep (on this
machine's cores or a Ray cluster), run every controller in both experiments, and write the report."""

from __future__ import annotations

import re
import shutil
import time
from pathlib import Path

from invpend.agents import AGENTS
from invpend.controllers.policy import POLICY
from invpend.evaluation.robustness import parse_axis, robustness_map
from invpend.reproduction import report
from invpend.reproduction.analysis import HELD_GROUPS, RIG_GROUP
from invpend.reproduction.experiments import ABLATION, agent_runs, classical_runs, train_config
from invpend.reproduction.results import Plan
from invpend.runs.keeping import KEPT
from invpend.runs.sweep import Job, run_sweep
from invpend.training.validation import DRAWN_PLANTS

__all__ = ["Plan", "jobs", "reproduce"]


def _ablation_cell(switches: dict) -> str:
    return "improved-ddpg-fast-" + "-".join(f"no-{k}" for k in switches)


PAPER_AGENTS = ("ddpg", "improved-ddpg")
"""The agents the paper compares, trained with its preset too; every agent of :data:`~invpend.agents.AGENTS` is
trained with the fast preset."""
RANDOMISED = "improved-ddpg-fast-randomised"
"""The cell of improved DDPG trained with domain randomisation."""
RANDOMISATION = ("pole_mass=0.5x:2x", "cart_friction=0:6x", "obs_noise=0:0.02", "action_delay=0:2")
"""The ranges its training plants are drawn from: those of the robustness grids (:data:`ROBUSTNESS_GRIDS`)."""
RANDOMISED_PAST_COMMANDS = 2
"""The randomised agent observes its last this many commands, the largest delay it is trained on: with them
the delayed plant's state is observable (the nominal agents keep the paper's observation)."""
HARDWARE_CELL = "improved-ddpg-hardware"
"""The cell of improved DDPG trained with ``--preset hardware``, on every effect of a real rig at once."""
RANDOMISED_RECIPE = (f"each episode's plant drawn from the grids' ranges ({', '.join(RANDOMISATION)}), observing "
                     f"its last {RANDOMISED_PAST_COMMANDS} commands, and keeping the policy that scored best on the "
                     f"validation suite over the nominal plant and {DRAWN_PLANTS} plants drawn from those ranges; its "
                     "success check stays on the nominal plant")
"""How the randomised agent is trained, in the report's words."""


def jobs(plan: Plan) -> list[Job]:
    """Every training run of ``plan``: the paper's agents with its preset, every agent with the fast preset, the
    ablation's variants, and improved DDPG with domain randomisation."""
    out = []
    for preset, budget, seeds, names in (("paper", plan.paper_episodes, plan.paper_seeds, PAPER_AGENTS),
                                         ("fast", plan.fast_episodes, plan.seeds, tuple(AGENTS))):
        for agent in names:
            cfg = train_config(agent, preset, budget)
            if preset == "fast":
                cfg = cfg.replace(patience=plan.patience)
            out += [Job(f"{agent}-{preset}", (("agent", agent), ("preset", preset)), s, cfg.replace(seed=s))
                    for s in seeds]
    cfg = train_config("improved-ddpg", "fast", plan.randomised_episodes)
    cfg = cfg.replace(patience=plan.patience, randomize=RANDOMISATION, validate_on="randomised",
                      agent_config=cfg.agent_config.replace(past_commands=RANDOMISED_PAST_COMMANDS))
    settings: tuple[tuple[str, object], ...] = (("agent", "improved-ddpg"), ("preset", "fast"),
                                                ("randomize", " ".join(RANDOMISATION)))
    out += [Job(RANDOMISED, settings, s, cfg.replace(seed=s)) for s in plan.randomised_seeds]
    cfg = train_config("improved-ddpg", "hardware", plan.randomised_episodes)
    cfg = cfg.replace(patience=plan.hardware_patience or cfg.patience)
    out += [Job(HARDWARE_CELL, (("agent", "improved-ddpg"), ("preset", "hardware")), s, cfg.replace(seed=s))
            for s in plan.randomised_seeds]
    for switches in ABLATION.values():
        if switches:  # stopped at the first success, whose policy they keep: the ablation compares those
            cfg = train_config("improved-ddpg", "fast", plan.fast_episodes, **switches).replace(eval_every=0)
            settings = (("agent", "improved-ddpg"), ("preset", "fast"),
                        *((f"agent_config.{k}", v) for k, v in switches.items()))
            out += [Job(_ablation_cell(switches), settings, s, cfg.replace(seed=s)) for s in plan.seeds]
    return out


def _trained(plan: Plan, out: Path, log, backend: str, workers: int | None, address: str | None):
    """Every run the plan trains, finished ones reused and unfinished ones resumed: the sweep's results."""
    todo = jobs(plan)
    log(f"training {len(todo)} runs ({len(plan.seeds)} seeds per fast-preset group, {len(plan.paper_seeds)} per "
        f"paper-preset agent) on the {backend} backend")
    done = []

    def on_done(job, row):
        done.append(job)
        log(f"  [{len(done)}/{len(todo)}] {job.cell} seed {job.seed}: {row.get('status')}")

    return run_sweep(todo, out / "runs", backend, workers, address, replace_mismatched=True, on_done=on_done)


def _held(plan: Plan, training: dict, randomised, n: int) -> tuple[dict, dict]:
    """(held by the suite's groups, held by each agent's policies) on every map's grid, each map run once."""
    nominal = training[("improved-ddpg", "fast")]
    suite_groups = dict(zip(HELD_GROUPS, [(nominal, KEPT["first_success"]), (nominal, POLICY), (randomised, POLICY)],
                            strict=True))
    agent_groups = {agent: (training[(agent, "fast")], POLICY) for agent in AGENTS}
    both = held_by_seed({**suite_groups, **agent_groups}, len(plan.randomised_seeds), n)
    held, held_agents = ({grid: {g: by_group[g] for g in groups} for grid, by_group in both.items()}
                         for groups in (suite_groups, agent_groups))
    return held, held_agents


def reproduce(out: Path, plan: Plan, log=print, backend: str = "local", workers: int | None = None,
              address: str | None = None, command: str = "", publish: Path | None = None) -> dict:
    """Train (reusing finished runs, resuming unfinished ones), run every controller in both experiments,
    and write the report into ``out``; ``backend``, ``workers`` and ``address`` as for
    :func:`invpend.runs.sweep.run_sweep`.

    :param command: the command line, named on the results page
    :param publish: a documentation folder (``docs``) to copy the results page and its figures into

    :return: the figures and tables written (:func:`invpend.reproduction.report.build`)
    """
    t0 = time.perf_counter()
    out = Path(out)
    sweep = _trained(plan, out, log, backend, workers, address)
    training = {(agent, "fast"): sweep.cell(f"{agent}-fast") for agent in AGENTS}
    training |= {(agent, "paper"): sweep.cell(f"{agent}-paper") for agent in PAPER_AGENTS}
    ablation_results = {variant: sweep.cell(_ablation_cell(sw)) if sw else training[("improved-ddpg", "fast")]
                        for variant, sw in ABLATION.items()}
    randomised = sweep.cell(RANDOMISED)
    hardware = sweep.cell(HARDWARE_CELL)
    log("running the experiments")
    all_runs = [agent_runs(agent, training[(agent, "fast")]) for agent in AGENTS] + classical_runs()
    faithful = [agent_runs(agent, training[(agent, "paper")]) for agent in PAPER_AGENTS]
    first_success = [agent_runs(agent, training[(agent, "fast")], KEPT["first_success"]) for agent in AGENTS]
    ablation = {variant: (results, agent_runs(variant, results, POLICY if sw else KEPT["first_success"]))
                for (variant, results), sw in zip(ablation_results.items(), ABLATION.values(), strict=True)}
    log("robustness maps")
    n = 8 if plan.quick else 12
    maps = robustness_maps(training, randomised, n)
    held, held_agents = _held(plan, training, randomised, n)
    log("the effects of real rigs")
    nominal = training[("improved-ddpg", "fast")]
    rig_groups = {HELD_GROUPS[1]: (nominal, POLICY), HELD_GROUPS[2]: (randomised, POLICY),
                  RIG_GROUP: (hardware, POLICY)}
    rig = rig_maps(hardware, n), held_by_seed(rig_groups, len(plan.randomised_seeds), n, RIG_GRIDS)
    wall = time.perf_counter() - t0
    written = report.build(out, training, ablation, all_runs, plan, wall, faithful, maps,
                           kept=list(zip(first_success, all_runs[:len(AGENTS)], strict=True)), held=held,
                           randomised_recipe=RANDOMISED_RECIPE, held_agents=held_agents, command=command, rig=rig)
    log(f"report written to {out / 'report.html'} and {out / 'report.md'} in {wall / 60:.1f} min")
    if publish is not None:
        log(f"results page published to {publish_results(out, Path(publish))}")
    return written


def publish_results(out: Path, docs: Path) -> Path:
    """Copy the results page of the report in ``out`` into the documentation folder ``docs``, with the
    figures it shows (into ``docs/figures``, where the page finds them)."""
    page = (out / report.RESULTS_PAGE).read_text()
    (docs / "figures").mkdir(parents=True, exist_ok=True)
    for name in sorted(set(re.findall(r"\]\(figures/([^)]+)\)", page))):
        shutil.copyfile(out / "figures" / name, docs / "figures" / name)
    target = docs / report.RESULTS_PAGE
    target.write_text(page)
    return target


ROBUSTNESS_GRIDS = {
    "mass-friction": ("pole_mass=0.5x:2x:{n}", "cart_friction=0:6x:{n}"),
    "sensing": ("obs_noise=0:0.02:{n}", "action_delay=0:2:3"),
}
"""The report's two robustness grids: the plant's pole mass and cart friction, and the measurement noise
and actuation delay of real hardware."""


RIG = {"coulomb_friction": 0.5, "theta_counts": 2048, "x_resolution": 5e-5, "pivot_friction": 0.002}
"""The rig of the report's all-effects grid: dry friction, encoders and hinge friction at every point."""
RIG_GRIDS = {
    "rig-actuator": (("actuator_lag=0:0.05:{n}", "coulomb_friction=0:1:{n}"), {}),
    "rig-sensing": (("theta_counts=512:4096:{n}", "action_delay=0:2:3"), {}),
    "rig-all": (("actuator_lag=0:0.05:{n}", "force_deadband=0:1:{n}"), RIG),
}
"""Section (k)'s grids, name -> (axes, variables set at every point): the actuator's lag against dry friction,
the pole's encoder against a delay, and lag against a dead zone on a rig with every other effect."""


def _grids(n: int, grids: dict | None = None) -> dict:
    """name -> (axes, base) of ``grids`` (default :data:`ROBUSTNESS_GRIDS`, which set nothing else)."""
    grids = grids if grids is not None else {name: (axes, {}) for name, axes in ROBUSTNESS_GRIDS.items()}
    return {name: ([parse_axis(a.format(n=n)) for a in axes], base) for name, (axes, base) in grids.items()}


def rig_maps(hardware: dict, n: int) -> dict:
    """grid name -> the maps on :data:`RIG_GRIDS` of energy-LQR and of the hardware agent's lowest solved seed."""
    controllers = [("energy-lqr", "energy-lqr")]
    solved = sorted(s for s, r in hardware.items() if r.first_success)
    if solved:
        controllers.append(("improved-ddpg-hardware", f"policy:{hardware[solved[0]].out}"))
    return {name: [(label, robustness_map(c, axes, base=base)) for label, c in controllers]
            for name, (axes, base) in _grids(n, RIG_GRIDS).items()}


def robustness_maps(training: dict, randomised: dict, n: int) -> dict:
    """grid name -> the maps of every controller: the classical ones, each agent's fast-preset policy of its
    lowest solved seed (the one the report's figures show) and the randomised agent's of its lowest."""
    controllers = [(name, name) for name in ("pid", "lqr", "energy-lqr")]
    groups = [(f"{agent} (fast preset)", training.get((agent, "fast"), {})) for agent in AGENTS]
    for label, runs in [*groups, ("improved-ddpg-randomised (fast preset)", randomised)]:
        solved = sorted(s for s, r in runs.items() if r.first_success)
        if solved:
            controllers.append((label, f"policy:{runs[solved[0]].out}"))
    return {name: [(label, robustness_map(c, axes)) for label, c in controllers]
            for name, (axes, _) in _grids(n).items()}


def held_by_seed(groups: dict, n_seeds: int, n: int, grids: dict | None = None) -> dict:
    """grid name -> group -> the fraction of the grid each of the group's first ``n_seeds`` seeds holds with
    its policy ``name`` (groups: name -> (runs, policy name)); seeds without that policy are left out. A policy
    that two groups share (the nominal agent's kept one is an agent's too) is mapped once. ``grids`` as for
    :func:`_grids`."""
    maps: dict[tuple[str, str], float] = {}

    def held(controller, grid, axes, base):
        if (controller, grid) not in maps:
            maps[(controller, grid)] = robustness_map(controller, axes, base=base).held_fraction
        return maps[(controller, grid)]

    def fractions(runs, policy, grid, axes, base):
        folders = [runs[s].out for s in sorted(runs)[:n_seeds]]
        return [held(f"policy:{f}/{policy}.npz", grid, axes, base) for f in folders
                if (f / f"{policy}.npz").is_file()]

    return {name: {group: fractions(runs, policy, name, axes, base) for group, (runs, policy) in groups.items()}
            for name, (axes, base) in _grids(n, grids).items()}
