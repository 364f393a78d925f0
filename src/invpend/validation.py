"""The validation suite that picks which policy of a training run to keep.

Five deterministic 25 s episodes from hanging on the nominal plant: no disturbance, Simulink's white noise
with seeds 1, 2 and 3, and the paper's pulse train. None shares a seed with the report's experiments
(white noise with seed 23341), so a policy chosen here is not chosen on the numbers it is judged by.

Score (larger is better): minus the mean over the suite of the settled max |theta| (t >= 5 s, rad) of each
episode, counting an episode that is not held (:func:`invpend.evaluation.held_metrics`) at pi, the largest
wrapped angle. A held episode's settled max |theta| is below 0.2 rad, so a policy that holds every episode
outscores any that does not; among those, the steadier one wins.
"""

from __future__ import annotations

import math

import numpy as np

from invpend._jax import jax, jnp
from invpend.agents import ddpg
from invpend.disturbances import NoDisturbance, Pulse, WhiteNoise
from invpend.evaluation import held_metrics
from invpend.params import CONTROL_PERIOD
from invpend.task import initial_state
from invpend.training import TrainConfig, actor_law, no_commands
from invpend.variation import closed_loop, fixed

SUITE = {
    "no disturbance": NoDisturbance(),
    "white noise, seed 1": WhiteNoise(seed=1),
    "white noise, seed 2": WhiteNoise(seed=2),
    "white noise, seed 3": WhiteNoise(seed=3),
    "pulse train": Pulse(),
}
"""The validation episodes and their disturbances."""


def suite_forces(steps: int) -> np.ndarray:
    """The disturbance of every suite episode: (episodes, steps) in N."""
    return np.stack([d.forces(steps, CONTROL_PERIOD) for d in SUITE.values()])


def make_validation(cfg: TrainConfig):
    """``actor params -> states (episodes, steps + 1, 4)`` of the suite, all episodes in one vmapped loop."""
    nets = ddpg.networks(cfg.agent_config, cfg.plant.force_limit)
    limit = cfg.plant.force_limit
    forces = jnp.asarray(suite_forces(cfg.task.max_steps))
    plant = fixed({}, cfg.plant)
    start = initial_state("hanging")

    def states(actor_params):
        law = actor_law(nets, actor_params, limit)
        memory0 = no_commands(cfg)
        return jax.vmap(lambda d: closed_loop(law, memory0, start, d, plant, None, cfg.plant.substeps))(forces)

    return states


def score(states: np.ndarray, track_limit: float) -> tuple[float, int]:
    """(the suite's score, how many of its episodes were held)."""
    m = held_metrics(np.asarray(states), np.full(states.shape[0], track_limit))
    per_episode = np.where(m["held"], m["settled_max_abs_theta"], math.pi)
    return -float(np.mean(per_episode)), int(np.sum(m["held"]))
