"""The validation suite: judges a policy as a controller, and picks which policy of a training run to keep.

A policy that swings the pole up from exactly hanging once may have memorised one trajectory; a controller holds
starts and pushes it never trained on. The suite is :data:`EPISODES` deterministic episodes of the task's length,
drawn once from a seed of its own (:data:`SUITE_SEED`, numpy's generator: the same episodes on every machine):

- **starts** (:data:`STARTS`): near hanging with every state perturbed, at rest at any angle, and near upright;
  positions and speeds of the cart in shares of the rail (:data:`START_X`), so that a short rig's starts are
  inside its rail;
- **disturbances** (:data:`DISTURBANCES`, one per episode in turn): none, Simulink's white noise (seeds 1, 2, ...,
  none the experiments' 23341), the paper's pulse train, and :data:`PUSHES` pushes at random times after the
  swing-up's 5 s, of random sign and of :data:`PUSH_FORCE` N for :data:`PUSH_SECONDS`; every force in proportion to
  the rig's force limit (the paper's, 15 N, gives them in N as written).

An episode is **held** by the task's own criterion (:func:`invpend.envs.task.behavioural_success`: never off the
rail, within 0.2 rad by 5 s and to the end). A policy is a **controller** when it holds every episode, or the share
``TrainConfig.controller_share`` of them (:func:`is_controller`). All episodes run in one compiled, ``vmap``-ped loop.

A run trained with domain randomisation may also validate on the plants it was trained for
(``validate_on = "randomised"``): the same suite on each of :data:`DRAWN_PLANTS` plants drawn from its
``randomize`` ranges (sensor noise and delay included) with a fixed key, the same plants at every evaluation
and in every run of that configuration, beside the nominal plant. ``validate_ranges`` draws them from ranges of
their own instead: a run on a rig file (``--rig``) is judged on plants drawn from the fit's intervals.

Score (larger is better): minus the mean over the suite of the settled max |theta| (t >= 5 s, rad) of each
episode, counting an episode that is not held (:func:`invpend.evaluation.metrics.held_metrics`) at pi, the largest
wrapped angle. A held episode's settled max |theta| is below 0.2 rad, so a policy that holds more episodes
outscores any that holds fewer; among those that hold as many, the steadier one wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from invpend._jax import jax, jnp
from invpend.agents.interface import policy_network
from invpend.evaluation.metrics import held_metrics
from invpend.rig import step as rig
from invpend.rig.disturbances import Pulse, WhiteNoise
from invpend.rig.params import CONTROL_PERIOD, PlantParams
from invpend.rig.sensing import estimates_for
from invpend.rig.step import RigParams
from invpend.rig.variation import closed_loop, draw, fixed
from invpend.training.config import TrainConfig
from invpend.training.episode import actor_law, no_commands

SUITE_SEED = 31415
"""Draws the suite's starts and pushes (numpy's default generator)."""
STARTS = {"near hanging": 12, "any angle at rest": 10, "near upright": 10}
"""The suite's starts by kind, and how many of each, in this order."""
EPISODES = sum(STARTS.values())
"""The suite's episodes on one plant."""
START_X = 0.1
"""A start's cart position and speed: uniform within this share of the rail (m, and m/s)."""
HANGING_SPREAD = (0.5, 1.0)
"""A near-hanging start's pole: within this many rad of hanging, and this many rad/s."""
UPRIGHT_SPREAD = (0.15, 0.5)
"""A near-upright start's pole: within this many rad of upright, and this many rad/s."""
DISTURBANCES = ("none", "white noise", "pulse train", "pushes")
"""The episodes' disturbances, in turn."""
PUSHES = 2
"""Pushes in an episode that is pushed ..."""
PUSH_FORCE = (2.0, 4.0)
"""... each of a force drawn from this range (N at the paper's force limit) ..."""
PUSH_SECONDS = 0.1
"""... held this long (s) ..."""
PUSH_FROM = 6.0
"""... at a time drawn from this (s) to 3 s before the episode's end."""
FORCE_SCALE = PlantParams.force_limit
"""The force limit at which the disturbances are in N as written; a rig's are scaled by its limit over this."""
DRAWN_PLANTS = 8
"""Plants beside the nominal one in a validation on the randomised plants."""
PLANTS_SEED = 4242
"""Draws those plants and their sensor noise (the robustness maps' noise uses seed 0)."""


@dataclass(frozen=True)
class Suite:
    """The suite's episodes for one rig: their names, starts (episodes, 4) and disturbance forces (episodes, steps)
    in N, one per control period."""

    names: tuple[str, ...]
    starts: np.ndarray
    forces: np.ndarray


def _draw_starts(gen: np.random.Generator, rail: float) -> tuple[list[str], np.ndarray]:
    """The starts of :data:`STARTS`, in order, and their kinds."""
    kinds, starts = [], []
    for kind, n in STARTS.items():
        for _ in range(n):
            x, v = gen.uniform(-START_X, START_X, 2) * rail
            if kind == "near hanging":
                theta, omega = math.pi + gen.uniform(-1, 1) * HANGING_SPREAD[0], gen.uniform(-1, 1) * HANGING_SPREAD[1]
            elif kind == "near upright":
                theta, omega = gen.uniform(-1, 1) * UPRIGHT_SPREAD[0], gen.uniform(-1, 1) * UPRIGHT_SPREAD[1]
            else:
                theta, omega, v = gen.uniform(-math.pi, math.pi), 0.0, 0.0
            kinds.append(kind)
            starts.append((x, v, theta, omega))
    return kinds, np.asarray(starts, float)


def _pushes(gen: np.random.Generator, steps: int, dt: float) -> np.ndarray:
    t = np.arange(steps) * dt
    forces = np.zeros(steps)
    latest = max(PUSH_FROM, steps * dt - 3.0)
    for _ in range(PUSHES):
        at, size, sign = gen.uniform(PUSH_FROM, latest), gen.uniform(*PUSH_FORCE), gen.choice((-1.0, 1.0))
        forces += np.where((t >= at - 1e-9) & (t < at + PUSH_SECONDS - 1e-9), sign * size, 0.0)
    return forces


def suite(plant: PlantParams, steps: int) -> Suite:
    """The suite's episodes on ``plant`` (its rail, force limit and control period), each ``steps`` long."""
    gen = np.random.default_rng(SUITE_SEED)
    kinds, starts = _draw_starts(gen, plant.track_limit)
    dt, names, forces = plant.control_period, [], []
    for i, kind in enumerate(kinds):
        disturbance = DISTURBANCES[i % len(DISTURBANCES)]
        if disturbance == "none":
            f = np.zeros(steps)
        elif disturbance == "white noise":
            seed = i // len(DISTURBANCES) + 1
            f, disturbance = WhiteNoise(seed=seed).forces(steps, dt), f"white noise, seed {seed}"
        elif disturbance == "pulse train":
            f = Pulse().forces(steps, dt)
        else:
            f = _pushes(gen, steps, dt)
        names.append(f"{kind}, {disturbance}")
        forces.append(f * plant.force_limit / FORCE_SCALE)
    return Suite(tuple(names), starts, np.stack(forces))


def describe(duration: float) -> str:
    """The suite in words, for episodes of ``duration`` s: 'thirty-two 25 s episodes: 12 near hanging ...'."""
    starts = ", ".join(f"{n} {kind}" for kind, n in STARTS.items())
    noise = sum(1 for i in range(EPISODES) if DISTURBANCES[i % len(DISTURBANCES)] == "white noise")
    return (f"{EPISODES} episodes of {duration:g} s drawn with seed {SUITE_SEED}: {starts} (the cart within "
            f"{START_X:.0%} of the rail); in turn without disturbance, under white noise (seeds 1 to {noise}), under "
            f"the pulse train, and with {PUSHES} pushes of {PUSH_FORCE[0]:g} to {PUSH_FORCE[1]:g} N for "
            f"{PUSH_SECONDS:g} s at random times")


def drawn_plants(cfg: TrainConfig) -> RigParams | None:
    """The plants of a validation on the randomised plants, stacked; None for the nominal suite alone."""
    if cfg.validate_on != "randomised":
        return None
    keys = jax.random.split(jax.random.PRNGKey(PLANTS_SEED), DRAWN_PLANTS)
    return rig.stack([draw(cfg.validation_ranges, k, cfg.plant) for k in keys])


def track_limits(cfg: TrainConfig) -> np.ndarray:
    """Each suite episode's track limit, in the order of :func:`make_validation`'s states."""
    plants = drawn_plants(cfg)
    drawn = np.zeros(0) if plants is None else np.repeat(np.asarray(plants.track_limit), EPISODES)
    return np.concatenate([np.full(EPISODES, cfg.plant.track_limit), drawn])


def suite_loops(law, memory0, plant: PlantParams, steps: int, estimate: bool = False, plants: RigParams | None = None,
                noise_keys=None):
    """The suite run by ``law(memory, reading) -> (memory, force)``: the states (episodes, steps + 1, 4), all in one
    ``vmap``; on ``plant`` and then, when given, on each of ``plants`` (stacked) with its ``noise_keys``."""
    episodes = suite(plant, steps)
    starts, forces = jnp.asarray(episodes.starts), jnp.asarray(episodes.forces)
    nominal = fixed({}, plant)

    def on(v, key):
        return jax.vmap(lambda s, d: closed_loop(law, memory0, s, d, v, key, plant, estimate))(starts, forces)

    runs = on(nominal, None)
    if plants is None:
        return runs
    drawn = jax.vmap(on)(plants, noise_keys)
    return jnp.concatenate([runs, drawn.reshape((-1,) + drawn.shape[2:])])


def make_validation(cfg: TrainConfig):
    """``actor params -> states (episodes, steps + 1, 4)`` of the suite, all episodes in one vmapped loop: the
    nominal plant's, then those of each drawn plant."""
    actor = policy_network(cfg.agent_config)
    plants = drawn_plants(cfg)
    noise_keys = jax.random.split(jax.random.PRNGKey(PLANTS_SEED + 1), DRAWN_PLANTS)

    def states(actor_params):
        law = actor_law(actor, actor_params, cfg.plant.force_limit, cfg.plant if cfg.policy_guard else None)
        return suite_loops(law, no_commands(cfg), cfg.plant, cfg.episode_steps, cfg.estimates_velocities, plants,
                           noise_keys)

    return states


@dataclass(frozen=True)
class Judgement:
    """A controller on the suite: each episode's name, whether it was held, and its swing-up time (s, NaN where the
    pole did not end up balanced)."""

    names: tuple[str, ...]
    held: np.ndarray
    swing_up_time: np.ndarray

    @property
    def controller(self) -> bool:
        """It held every episode."""
        return bool(self.held.all())

    def by_start(self) -> dict[str, tuple[int, int]]:
        """(held, episodes) for each kind of start of :data:`STARTS`."""
        kinds = [name.split(", ")[0] for name in self.names]
        return {kind: (int(sum(h for k, h in zip(kinds, self.held, strict=True) if k == kind)), kinds.count(kind))
                for kind in STARTS}


def judge(controller, plant: PlantParams = PlantParams(), duration: float = 25.0, estimate: bool | None = None
          ) -> Judgement:
    """Whether ``controller`` (any :class:`~invpend.controllers.base.LawController`: a policy, LQR, energy-LQR) holds
    the suite on ``plant``, each episode ``duration`` s; ``estimate``: it reads encoder positions and velocities
    estimated from them (by default where the plant has encoders or the policy was trained so,
    :func:`invpend.rig.sensing.estimates_for`)."""
    if estimate is None:
        estimate = estimates_for(controller, plant, set())
    steps = max(1, int(round(duration / plant.control_period)))
    states = np.asarray(jax.jit(lambda: suite_loops(controller.law(), controller.initial_memory(), plant, steps,
                                                    estimate))())
    m = held_metrics(states, np.full(EPISODES, plant.track_limit), plant.control_period)
    return Judgement(suite(plant, steps).names, m["held"], m["swing_up_time"])


def score(states: np.ndarray, track_limit, dt: float = CONTROL_PERIOD) -> tuple[float, int]:
    """(the suite's score, how many of its episodes were held); ``track_limit``: one, or each episode's; ``dt``
    the control period."""
    m = held_metrics(np.asarray(states), np.broadcast_to(track_limit, states.shape[:1]), dt)
    per_episode = np.where(m["held"], m["settled_max_abs_theta"], math.pi)
    return -float(np.mean(per_episode)), int(np.sum(m["held"]))


def is_controller(held: int, episodes: int, share: float) -> bool:
    """Whether holding ``held`` of the suite's ``episodes`` makes a controller: at least the ``share`` of them."""
    return held >= math.ceil(share * episodes - 1e-9)
