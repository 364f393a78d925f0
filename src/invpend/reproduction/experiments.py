"""The paper's experiments (section 4.2) over seeds: the training configurations of either agent, and
every controller in the white-noise and pulse experiments, 10 s each.

The reinforcement-learning controllers and energy-LQR start hanging and must swing up; the PID (as
in the paper) and LQR start upright (:func:`invpend.controllers.registry.default_initial`). Each
agent's experiments are run with every seed's trained policy; the figures and trajectory files show
the first seed that reached a behavioural success (the lowest seed number).
"""

from __future__ import annotations

from invpend.agents import IMPROVEMENTS
from invpend.agents.config import AgentConfig
from invpend.controllers.policy import POLICY, load_policy
from invpend.controllers.registry import default_initial, make_controller
from invpend.envs.task import initial_state
from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import simulate
from invpend.reproduction.results import EXPERIMENT_DURATION, EXPERIMENTS, ControllerRuns
from invpend.rig.disturbances import scenario
from invpend.rig.params import PlantParams
from invpend.training.config import TrainConfig
from invpend.training.presets import apply_preset

CLASSICAL = ("pid", "lqr", "energy-lqr")
"""The classical controllers of the comparison."""
ABLATION = {"improved (all three)": {}, **{f"without {label}": {k: False} for k, label in IMPROVEMENTS.items()}}
"""The ablation's variants of improved DDPG: all three changes, and each one switched off."""


def train_config(agent: str, preset: str, max_episodes: int, **switches) -> TrainConfig:
    # the paper's comparison counts episodes to the first success, and the patience after it keeps the best policy
    cfg = TrainConfig(agent_config=AgentConfig.for_agent(agent, **switches),
                      max_episodes=max_episodes, checkpoint_every=50, stop="first-success")
    return apply_preset(cfg, preset)


def run_experiments(controller_factory, label: str, initial: str, seeds=(None,)) -> ControllerRuns:
    """Run the controller that ``controller_factory(seed)`` makes in both experiments for each seed."""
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
    p = PlantParams()
    return [run_experiments(lambda _, n=name: make_controller(n, p), name, default_initial(name)) for name in CLASSICAL]


def agent_runs(label: str, results: dict, policy: str = POLICY) -> ControllerRuns:
    """Experiments with every seed's trained policy (``policy``: which of the policies a run keeps; seeds
    without it are left out); the seeds that succeeded come first."""
    have = [s for s in results if (results[s].out / f"{policy}.npz").is_file()]
    order = sorted(have, key=lambda s: (results[s].first_success is None, s))
    return run_experiments(lambda s: load_policy(results[s].out, policy), label, "hanging", seeds=order)
