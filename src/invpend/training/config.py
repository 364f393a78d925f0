"""How a run is trained: :class:`TrainConfig`, the agent's hyperparameters and the loop around them."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from invpend.agents.config import AgentConfig, ImprovedDDPGConfig
from invpend.envs.task import (
    BALANCE_ANGLE,
    INITIAL_STATES,
    SUCCESS_WITHIN,
    TaskConfig,
)
from invpend.errors import InvalidValue, is_real, shown, whole_number
from invpend.rig.params import PlantParams
from invpend.rig.sensing import uses_encoders
from invpend.rig.variation import check_box, parse_range

STOP_RULES = ("controller", "first-success", "paper", "none")
LEGACY_STOP = {"success": "first-success"}
"""Stop rules by the names files written before a rule was renamed give them (read as the new names by
:mod:`invpend.runs.config_file`)."""
MAX_EPISODES = 1_000_000
"""The most episodes a run is given (and the longest interval between its checkpoints, evaluations, ...)."""
MAX_TOTAL_STEPS = 10_000_000_000
"""The largest step budget (``total_steps``)."""
MAX_SEED = 2**32 - 1
"""The largest seed: JAX's keys take 32 bits."""
MAX_RANGES = 64
"""The most ranges ``randomize`` (or ``validate_ranges``) lists (every variable of a rig is fewer)."""
PAPER_AVERAGES = ("cumulative", "window")
WARMUPS = ("uniform", "energy-lqr", "lqr", "pid")
"""What may act during the agent's ``random_steps``: uniformly random actions, or a classical controller."""
VALIDATE_ON = ("nominal", "randomised")
RANDOMIZE_FROM = ("start", "success")


@dataclass(frozen=True)
class TrainConfig:
    """How a run is trained: the agent's hyperparameters and the loop around them."""

    seed: int = 0
    """Seeds the networks' initialisation, the exploration noise and the minibatches."""
    max_episodes: int = 500
    """Training stops after this many episodes at the latest."""
    stop: str = "controller"
    """'controller': stop at the first policy that holds the validation suite's starts and pushes
    (:mod:`invpend.training.validation`, at least ``controller_share`` of its episodes), scored after every episode
    whose behavioural success check passes, and keep it;
    'first-success': at the first behavioural success, one deterministic episode from hanging
    (:func:`invpend.envs.task.behavioural_success`: the paper's comparison, and the default before the suite judged
    controllers);
    'paper': at the paper's criterion;
    'none': run all max_episodes."""
    controller_share: float = 1.0
    """The share of the validation suite's episodes a policy must hold to be a controller (1: every one)."""
    total_steps: int = 0
    """Training also stops once its environment steps reach this many, after the episode under way (SB3's
    ``total_timesteps``); 0: no step budget, ``max_episodes`` alone."""
    checkpoint_every: int = 10
    """Write a checkpoint every this many episodes (and at the end, and on Ctrl-C)."""
    paper_threshold: float = -400.0
    """The paper's stop value: average episode reward at least this (paper section 4.1)."""
    paper_average: str = "cumulative"
    """Which average ``stop = "paper"`` uses: 'cumulative', "the current total rewards divided by training
    episodes" (paper section 4.2), or 'window', the last ``paper_window`` episodes (the MathWorks example).
    ``progress.csv`` records both."""
    paper_window: int = 5
    """Episodes averaged by the windowed criterion (over the ones so far while fewer)."""
    true_q0_every: int = 10
    """Every this many episodes, run the full deterministic 25 s episode from hanging and record its true
    discounted return beside the critic's estimate there (``true_q0``, ``q0_hanging`` in ``progress.csv``):
    the overestimation the twin critics address. 1: after every episode."""
    initial: str = "hanging"
    """Where training episodes start (:func:`invpend.envs.task.initial_state`): 'hanging' (the paper's),
    'upright', 'random-hanging', 'random-upright' or 'anywhere'. The success check always starts hanging."""
    initial_noise: float = 0.05
    """Half-width of the random perturbation of the 'random-*' starts."""
    success_within: float = SUCCESS_WITHIN
    """Behavioural success: the pole must be within success_angle by this time (s) ..."""
    success_angle: float = BALANCE_ANGLE
    """... and stay within it to the end of the deterministic 25 s episode (rad)."""
    eval_every: int = 0
    """Every this many episodes, and after every episode whose behavioural success check passes, score the
    deterministic policy on the validation suite (:mod:`invpend.training.validation`) and keep the best-ranked one as
    ``policy.npz`` (the last as ``last-policy.npz``, the first successful one as ``first-success-policy.npz``). With
    ``stop = "controller"`` the policy is scored so even with 0, and the same files are kept. 0 with another stop rule:
    no evaluation; ``policy.npz`` is the last policy."""
    patience: int = 0
    """With evaluation: stop this many evaluations after the first controller (``stop = "controller"``) or the first
    success (``stop = "first-success"``) without a better rank on the validation suite. 0: stop there."""
    randomize: tuple[str, ...] = ()
    """Domain randomisation: ``NAME=LO:HI`` ranges (:mod:`invpend.rig.variation`: plant parameters, ``obs_noise``,
    ``action_delay``) from which each training episode's plant is drawn afresh, inside the compiled episode.
    The success check stays on the nominal plant, and the validation suite too unless ``validate_on``."""
    randomize_from: str = "start"
    """When the drawn plants begin: 'start' (from the first episode) or 'success' (a curriculum: the nominal plant
    until the first behavioural success, so that the swing-up is learnt on one plant, then drawn plants)."""
    validate_on: str = "nominal"
    """Where the validation suite runs: 'nominal' (the nominal plant) or 'randomised' (also on plants drawn from
    ``validate_ranges``, or ``randomize``'s without them: :func:`invpend.training.validation.drawn_plants`), so that a
    randomised run keeps the policy that does best on the plants it was trained for."""
    validate_ranges: tuple[str, ...] = ()
    """``NAME=LO:HI`` ranges (as ``randomize``'s) of the plants the suite is drawn on with ``validate_on =
    'randomised'``, apart from those training draws: ``--rig`` sets them to the rig file's intervals, so that a
    policy trained on the fitted plant alone is a controller of every rig its fit allows. Empty: ``randomize``'s."""
    warmup: str = "uniform"
    """What acts during the agent's first ``random_steps`` steps: 'uniform', uniformly random actions (as
    Stable-Baselines3 before ``learning_starts``); or a classical controller by name ('energy-lqr', 'lqr',
    'pid'; designed for the nominal plant and fed its true state), its force plus Gaussian noise of
    ``warmup_noise`` times the force limit: prior data from a controller the user already has, as
    learning from demonstrations does (DDPGfD, Vecerik et al. 2017; RLPD, Ball et al. 2023). The agent
    learns from these transitions as from its own; its episodes count as training episodes."""
    warmup_noise: float = 0.2
    """The standard deviation of the noise on a controller's warm-up commands, as a fraction of the force
    limit (0.2: 3 N, the fast preset's exploration noise)."""
    track_guard: bool = False
    """*Ours*, an option: guard the track's ends in the training episodes (:mod:`invpend.envs.guard`, a real rig's
    software limit): where the cart could no longer stop before an end, full force toward the centre replaces the
    command, and the agent learns from the command applied. The success check and the evaluations run without
    it."""
    policy_guard: bool = False
    """*Ours*, an option (with ``track_guard``): the controller is the policy behind the same guard, on the reading it
    acts on, as a rig's software limit would be: the success check, the validation suite, the policy file, its
    ``predict`` and the exported ONNX and C files all include it. On a short rail a policy trained with the guard
    leans on it (rail of 0.8 m: three of seven policies held the suite behind it, none without it). False: the guard
    is training's alone, and the policy is judged and exported without it."""
    rig: str = ""
    """The rig file (``invpend identify``'s) the plant and its drawn ranges came from, '' for none: a record of
    where ``plant`` came from, which it holds."""
    agent_config: AgentConfig = ImprovedDDPGConfig()
    """The agent's hyperparameters: its dataclass, which names the agent (:attr:`agent`; ``AgentConfig.for_agent(name)``
    gives an agent's defaults)."""
    task: TaskConfig = TaskConfig()
    """Reward weights and episode length."""
    plant: PlantParams = PlantParams()
    """The plant trained on."""

    def __post_init__(self) -> None:
        for name, kind in (("agent_config", AgentConfig), ("task", TaskConfig), ("plant", PlantParams)):
            if not isinstance(getattr(self, name), kind):
                raise InvalidValue(f"{name} must be a {kind.__name__}, got "
                                   f"{shown(getattr(self, name))}")
        _ = self.agent  # the shared hyperparameters alone name no agent
        if self.stop not in STOP_RULES:
            raise InvalidValue(f"unknown stop rule {self.stop!r}; choose from {', '.join(STOP_RULES)}")
        if self.paper_average not in PAPER_AVERAGES:
            raise InvalidValue(f"paper_average must be one of {', '.join(PAPER_AVERAGES)}, "
                               f"got {shown(self.paper_average)}")
        for name in ("max_episodes", "checkpoint_every", "paper_window", "true_q0_every"):
            _check_whole(name, getattr(self, name), 1, MAX_EPISODES)
        _check_whole("seed", self.seed, 0, MAX_SEED)
        _check_whole("total_steps", self.total_steps, 0, MAX_TOTAL_STEPS)
        if self.initial not in INITIAL_STATES:
            raise InvalidValue(f"unknown initial state {self.initial!r}; choose from {', '.join(INITIAL_STATES)}")
        if not (math.isfinite(self.success_within) and self.success_within > 0):
            raise InvalidValue("success_within must be a positive number of seconds")
        if not (isinstance(self.success_angle, (int, float)) and 0 < self.success_angle < math.inf):
            raise InvalidValue(f"success_angle must be a positive number of radians (|theta| below it counts as "
                               f"balanced), got {shown(self.success_angle)}")
        for name in ("track_guard", "policy_guard"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidValue(f"{name} must be true or false, got {shown(getattr(self, name))}")
        if self.policy_guard and not self.track_guard:
            raise InvalidValue("policy_guard keeps the track guard in the policy: it needs track_guard = true")
        self.task.steps(self.plant.control_period)  # an episode's length in steps within bounds
        self._check_warmup()
        self._check_evaluation_and_randomisation()

    @property
    def agent(self) -> str:
        """The agent's name (:data:`invpend.agents.AGENTS`: 'ddpg', 'improved-ddpg', 'td3' or 'sac'), which its
        hyperparameters' dataclass names (:attr:`AgentConfig.agent`)."""
        return self.agent_config.agent

    def _check_warmup(self) -> None:
        if self.warmup not in WARMUPS:
            raise InvalidValue(f"unknown warmup {self.warmup!r}; choose from {', '.join(WARMUPS)}")
        noise = self.warmup_noise
        if not is_real(noise) or not (0 <= noise < math.inf):
            raise InvalidValue(f"warmup_noise must be a number >= 0, got {shown(noise)}")
        if self.warmup != "uniform" and self.agent_config.random_steps < 1:
            raise InvalidValue(f"warmup = {self.warmup!r} acts during the agent's random_steps; set random_steps >= 1")

    def _check_evaluation_and_randomisation(self) -> None:
        for name in ("eval_every", "patience"):
            _check_whole(name, getattr(self, name), 0, MAX_EPISODES)
        if self.patience and not (self.eval_every and self.stop in ("controller", "first-success")):
            raise InvalidValue("patience needs stop = 'controller' or 'first-success' and eval_every >= 1 (it counts "
                               "evaluations)")
        share = self.controller_share
        if not is_real(share) or not 0 < share <= 1:
            raise InvalidValue(f"controller_share must be a share in (0, 1], got {shown(share)}")
        checked = [("randomize", self.randomization)]
        if self.validate_ranges:  # without them the validation draws randomize's, checked already
            checked.append(("validate_ranges", self.validation_ranges))
        for name, ranges in checked:
            names = [variable for variable, _, _ in ranges]
            if len(set(names)) < len(names):
                raise InvalidValue(f"{name} names a variable twice")
            check_box({variable: (lo, hi) for variable, lo, hi in ranges}, self.plant)
        if self.validate_on not in VALIDATE_ON:
            raise InvalidValue(f"validate_on must be one of {', '.join(VALIDATE_ON)}, got {shown(self.validate_on)}")
        if self.validate_on == "randomised" and not self.validation_ranges:
            raise InvalidValue("validate_on = 'randomised' needs randomize or validate_ranges ranges to draw the "
                               "plants from")
        if self.validate_ranges and self.validate_on != "randomised":
            raise InvalidValue("validate_ranges are the plants of validate_on = 'randomised'; set it")
        if self.randomize_from not in RANDOMIZE_FROM:
            raise InvalidValue(f"randomize_from must be one of {', '.join(RANDOMIZE_FROM)}, "
                               f"got {shown(self.randomize_from)}")
        if self.randomize_from != "start" and not self.randomize:
            raise InvalidValue("randomize_from needs randomize ranges to draw the plants from")

    @property
    def judged(self) -> bool:
        """The run scores its policies on the validation suite: every ``eval_every`` episodes, or to stop at a
        controller."""
        return bool(self.eval_every) or self.stop == "controller"

    @property
    def episode_steps(self) -> int:
        """An episode's steps: the task's duration at the plant's control period (:meth:`TaskConfig.steps`)."""
        return self.task.steps(self.plant.control_period)

    @property
    def estimates_velocities(self) -> bool:
        """The agent sees encoder positions and velocities estimated from them (:mod:`invpend.rig.sensing`): the
        plant, or a randomised range, has an encoder. Its policy file records it, and its export holds the
        estimator."""
        return uses_encoders(self.plant, [name for name, _, _ in self.randomization])

    @property
    def randomization(self) -> tuple[tuple[str, float, float], ...]:
        """``randomize`` as (name, lo, hi) in absolute units, scaled ones resolved against ``plant``."""
        return _ranges("randomize", self.randomize, self.plant)

    @property
    def validation_ranges(self) -> tuple[tuple[str, float, float], ...]:
        """The ranges the validation suite's drawn plants come from, as :attr:`randomization`: ``validate_ranges``,
        or ``randomize``'s without them."""
        if self.validate_ranges:
            return _ranges("validate_ranges", self.validate_ranges, self.plant)
        return self.randomization

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def _check_whole(name: str, value: Any, low: int, high: int) -> None:
    """:class:`InvalidValue` unless ``value`` is a Python int in [low, high]: a configuration holds what it is given,
    and a numpy integer is not what a configuration file writes (``int(value)`` makes it one)."""
    whole_number(name, value, low, high)
    if type(value) is not int:
        raise InvalidValue(f"{name} must be a Python int, got {type(value).__name__} {shown(value)}: give int(value)")


def _ranges(name: str, ranges: Any, plant: PlantParams) -> tuple[tuple[str, float, float], ...]:
    """``ranges`` (``NAME=LO:HI`` strings) as (name, lo, hi) in absolute units, scaled ones resolved against
    ``plant``."""
    if isinstance(ranges, str) or not all(isinstance(r, str) for r in ranges):
        raise InvalidValue(f"{name} must be a list of 'NAME=LO:HI' strings, got {shown(ranges)}")
    if len(ranges) > MAX_RANGES:
        raise InvalidValue(f"{name} lists {len(ranges)} ranges; at most {MAX_RANGES}")
    return tuple(parse_range(r, plant) for r in ranges)
