"""The validation suite that picks which policy of a training run to keep.

Five deterministic 25 s episodes from hanging on the nominal plant: no disturbance, Simulink's white noise
with seeds 1, 2 and 3, and the paper's pulse train. None shares a seed with the report's experiments
(white noise with seed 23341), so a policy chosen here is not chosen on the numbers it is judged by.

A run trained with domain randomisation may also validate on the plants it was trained for
(``validate_on = "randomised"``): the same five episodes on each of :data:`DRAWN_PLANTS` plants drawn from its
``randomize`` ranges (sensor noise and delay included) with a fixed key, the same plants at every evaluation
and in every run of that configuration, beside the nominal plant.

Score (larger is better): minus the mean over the suite of the settled max |theta| (t >= 5 s, rad) of each
episode, counting an episode that is not held (:func:`invpend.evaluation.metrics.held_metrics`) at pi, the largest
wrapped angle. A held episode's settled max |theta| is below 0.2 rad, so a policy that holds every episode
outscores any that does not; among those, the steadier one wins.
"""

from __future__ import annotations

import math

import numpy as np

from invpend._jax import jax, jnp
from invpend.agents.interface import policy_network
from invpend.envs.task import initial_state
from invpend.evaluation.metrics import held_metrics
from invpend.rig import step as rig
from invpend.rig.disturbances import NoDisturbance, Pulse, WhiteNoise
from invpend.rig.params import CONTROL_PERIOD
from invpend.rig.step import RigParams
from invpend.rig.variation import closed_loop, draw, fixed
from invpend.training.config import TrainConfig
from invpend.training.episode import actor_law, no_commands

SUITE = {
    "no disturbance": NoDisturbance(),
    "white noise, seed 1": WhiteNoise(seed=1),
    "white noise, seed 2": WhiteNoise(seed=2),
    "white noise, seed 3": WhiteNoise(seed=3),
    "pulse train": Pulse(),
}
"""The validation episodes and their disturbances."""
DRAWN_PLANTS = 8
"""Plants beside the nominal one in a validation on the randomised plants."""
PLANTS_SEED = 4242
"""Draws those plants and their sensor noise (the robustness maps' noise uses seed 0)."""


def suite_forces(steps: int, dt: float = CONTROL_PERIOD) -> np.ndarray:
    """The disturbance of every suite episode: (episodes, steps) in N, at the control period ``dt``."""
    return np.stack([d.forces(steps, dt) for d in SUITE.values()])


def drawn_plants(cfg: TrainConfig) -> RigParams | None:
    """The plants of a validation on the randomised plants, stacked; None for the nominal suite alone."""
    if cfg.validate_on != "randomised":
        return None
    keys = jax.random.split(jax.random.PRNGKey(PLANTS_SEED), DRAWN_PLANTS)
    return rig.stack([draw(cfg.randomization, k, cfg.plant) for k in keys])


def track_limits(cfg: TrainConfig) -> np.ndarray:
    """Each suite episode's track limit, in the order of :func:`make_validation`'s states."""
    plants = drawn_plants(cfg)
    drawn = np.zeros(0) if plants is None else np.repeat(np.asarray(plants.track_limit), len(SUITE))
    return np.concatenate([np.full(len(SUITE), cfg.plant.track_limit), drawn])


def make_validation(cfg: TrainConfig):
    """``actor params -> states (episodes, steps + 1, 4)`` of the suite, all episodes in one vmapped loop: the
    nominal plant's five, then five for each drawn plant."""
    actor = policy_network(cfg.agent_config)
    limit = cfg.plant.force_limit
    forces = jnp.asarray(suite_forces(cfg.episode_steps, cfg.plant.control_period))
    nominal, plants = fixed({}, cfg.plant), drawn_plants(cfg)
    start = initial_state("hanging")
    memory0 = no_commands(cfg)
    noise_keys = jax.random.split(jax.random.PRNGKey(PLANTS_SEED + 1), DRAWN_PLANTS)

    def on(law, plant, key):
        return jax.vmap(lambda d: closed_loop(law, memory0, start, d, plant, key, cfg.plant,
                                              cfg.estimates_velocities))(forces)

    def states(actor_params):
        law = actor_law(actor, actor_params, limit)
        runs = on(law, nominal, None)
        if plants is None:
            return runs
        drawn = jax.vmap(lambda v, k: on(law, v, k))(plants, noise_keys)
        return jnp.concatenate([runs, drawn.reshape((-1,) + drawn.shape[2:])])

    return states


def score(states: np.ndarray, track_limit, dt: float = CONTROL_PERIOD) -> tuple[float, int]:
    """(the suite's score, how many of its episodes were held); ``track_limit``: one, or each episode's; ``dt``
    the control period."""
    m = held_metrics(np.asarray(states), np.broadcast_to(track_limit, states.shape[:1]), dt)
    per_episode = np.where(m["held"], m["settled_max_abs_theta"], math.pi)
    return -float(np.mean(per_episode)), int(np.sum(m["held"]))
