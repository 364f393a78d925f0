"""The paper's experiments (section 4.2) over seeds: training both agents, then every controller in
the white-noise and pulse experiments, 10 s each.

The reinforcement-learning controllers and energy-LQR start hanging and must swing up; the PID (as
in the paper) and LQR start upright. Each agent's experiments are run with every seed's trained
policy; the tables give the median and range over seeds, and the figures and trajectory files show
the first seed that reached a behavioural success (the lowest seed number).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from invpend.agents.ddpg import AgentConfig
from invpend.presets import apply_preset
from invpend.training import TrainConfig

EXPERIMENTS = ("white-noise", "pulse")
EXPERIMENT_DURATION = 10.0
AGENTS = ("ddpg", "improved-ddpg")
ABLATION = {
    "improved (all three)": {},
    "without twin critics": {"twin_critics": False},
    "without target smoothing": {"target_smoothing": False},
    "without small pool": {"small_pool": False},
}


@dataclass
class Plan:
    """What ``invpend reproduce`` runs."""

    seeds: list[int]
    paper_episodes: int = 200
    """Episode budget of the paper's preset (it stays in the local optimum; the budget bounds it)."""
    fast_episodes: int = 150
    """Episode budget of the fast preset (stops at the first behavioural success)."""
    ablation: bool = True
    quick: bool = False

    @classmethod
    def full(cls, n_seeds: int = 5) -> "Plan":
        return cls(seeds=list(range(n_seeds)))

    @classmethod
    def quick_plan(cls, n_seeds: int = 2) -> "Plan":
        return cls(seeds=list(range(n_seeds)), paper_episodes=40, fast_episodes=60, ablation=True, quick=True)


def train_config(agent: str, preset: str, max_episodes: int, **switches) -> TrainConfig:
    cfg = TrainConfig(agent=agent, agent_config=AgentConfig.for_agent(agent, **switches),
                      max_episodes=max_episodes, checkpoint_every=25)
    return apply_preset(cfg, preset)


def train_group(cfg: TrainConfig, seeds: list[int], folder: Path) -> dict:
    """Train (or reuse, or resume) ``seeds`` of ``cfg`` in ``folder``; returns the runs by seed."""
    from invpend.checkpoint import CheckpointError
    from invpend.runner import train_seeds

    if folder.exists():
        try:
            return train_seeds(cfg, seeds, folder, resume=True)
        except CheckpointError:
            # A run of another configuration (for example an earlier --quick): start this group anew.
            shutil.rmtree(folder)
    return train_seeds(cfg, seeds, folder, resume=False)


@dataclass
class ControllerRuns:
    """One controller in both experiments, over seeds (one entry for a classical controller)."""

    label: str
    initial: str
    metrics: dict = field(default_factory=dict)  # experiment -> list of metric dicts (one per seed)
    shown: dict = field(default_factory=dict)  # experiment -> the Trajectory drawn and saved
    seeds: list = field(default_factory=list)


def run_experiments(controller_factory, label: str, initial: str, seeds=(None,)) -> ControllerRuns:
    """Run the controller that ``controller_factory(seed)`` makes in both experiments for each seed."""
    from invpend.disturbances import scenario
    from invpend.evaluation import metrics, simulate
    from invpend.params import PlantParams
    from invpend.task import initial_state

    runs = ControllerRuns(label, initial, seeds=list(seeds))
    for exp in EXPERIMENTS:
        runs.metrics[exp] = []
        for i, seed in enumerate(seeds):
            traj = simulate(controller_factory(seed), PlantParams(), scenario(exp), initial_state(initial),
                            EXPERIMENT_DURATION)
            runs.metrics[exp].append(metrics(traj))
            if i == 0:
                runs.shown[exp] = traj
    return runs


def classical_runs() -> list[ControllerRuns]:
    from invpend.controllers import LQR, DualLoopPID, EnergySwingUp
    from invpend.params import PlantParams

    p = PlantParams()
    return [
        run_experiments(lambda _: DualLoopPID(), "pid", "upright"),
        run_experiments(lambda _: LQR(p), "lqr", "upright"),
        run_experiments(lambda _: EnergySwingUp(p), "energy-lqr", "hanging"),
    ]


def agent_runs(label: str, results: dict) -> ControllerRuns:
    """Experiments with every seed's trained policy; the seeds that succeeded come first."""
    from invpend.controllers.policy import load_policy

    order = sorted(results, key=lambda s: (results[s].first_success is None, s))
    return run_experiments(lambda s: load_policy(results[s].out), label, "hanging", seeds=order)


def summary(values) -> tuple[float, float, float]:
    """(median, min, max) of the finite values; NaNs where there are none."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return (math.nan, math.nan, math.nan)
    return (float(np.median(v)), float(v.min()), float(v.max()))


def reproduce(out: Path, plan: Plan, log=print) -> dict:
    """Train everything the report needs (reusing finished runs, resuming unfinished ones), run every
    controller in both experiments, and write the report into ``out``."""
    import time

    from invpend import report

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
        if not plan.ablation:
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
