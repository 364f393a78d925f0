"""Every agent's hyperparameters: each agent's configuration is one frozen dataclass, its own fields on the ones every
agent reads (:class:`AgentConfig`), which are grouped in sections, each a dataclass of its own with its fields'
docstrings and ranges (:class:`SmallPool`, :class:`NStepReturns`, :class:`LearnedModel`) that :class:`AgentConfig`
is made of. A hyperparameter is a field of the agent's dataclass, read there (``cfg.noise``, ``cfg.small_pool``) and
set by its name (:meth:`AgentConfig.replace`, :meth:`AgentConfig.for_agent`) in Python, in the configuration file
and on the command line alike; a name the agent does not read is refused with one line that says who reads it.

The agents' dataclasses (:class:`DDPGConfig`, :class:`ImprovedDDPGConfig`, :class:`TD3Config`, :class:`SACConfig`),
each with its agent's defaults, are named by their registrations (:data:`invpend.agents.AGENTS`;
:func:`hyperparameters`), each one agent's, so that a configuration names its agent (:attr:`AgentConfig.agent`), and
re-exported by the agents' modules. They live here, below the agents' modules, so that a configuration is built and
checked without importing an agent (or JAX); the import-linter contract in ``pyproject.toml`` keeps that order.
:func:`check_fields` is the one check of every one of them, over the ranges each class declares (``RANGES``,
``CHOICES``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from invpend.agents import AGENTS, registration
from invpend.envs.task import OBS_DIM, TaskConfig
from invpend.errors import InvalidValue, is_whole, shown

__all__ = ["SECTIONS", "SHARED", "AgentConfig", "CriticsConfig", "DDPGConfig", "DeterministicConfig",
           "ImprovedDDPGConfig", "LearnedModel", "NStepReturns", "SACConfig", "SmallPool", "TD3Config", "applies",
           "carried_to", "check_fields", "default_of", "hanging_value", "hyperparameters", "non_negative",
           "other_agents_names", "own_table", "positive", "whole_at_least", "whole_in"]


def positive(v):
    return v > 0


def non_negative(v):
    return v >= 0


MAX_TRANSITIONS = 10_000_000
"""The most transitions a pool holds: about 0.6 GB of float32 for the paper's observation; more asks for memory a
laptop has not."""
MAX_WIDTH = 4096
"""The widest hidden layer a network takes."""


def whole_in(low: int, high: int) -> tuple:
    """A range for :func:`check_fields`: a whole number (not a bool) from ``low`` to ``high``, and its words."""
    return (lambda v: is_whole(v, low, high), f"a whole number from {low} to {high:,}")


def whole_at_least(low: int):
    """A predicate for :func:`check_fields`: a whole number (not a bool) >= ``low``."""
    return lambda v: is_whole(v, low)


def check_fields(obj, ranges: dict, choices: dict | None = None) -> None:
    """:class:`~invpend.errors.InvalidValue` naming the first field of ``obj`` outside its range (``ranges``: name ->
    (predicate, its words)) or not one of its ``choices``: the one check of every hyperparameter dataclass."""
    for f in dataclasses.fields(obj):  # numpy's numbers stand for Python's (a config file writes Python's)
        value = getattr(obj, f.name)
        if isinstance(value, (np.integer, np.floating)) and not isinstance(value, np.bool_):
            object.__setattr__(obj, f.name, value.item())
    for name, (ok, rule) in ranges.items():
        if not ok(getattr(obj, name)):
            raise InvalidValue(f"{name} must be {rule}, got {getattr(obj, name)!r}")
    for name, options in (choices or {}).items():
        if getattr(obj, name) not in options:
            raise InvalidValue(f"{name} must be one of {', '.join(map(repr, options))}, got {getattr(obj, name)!r}")


@dataclass(frozen=True)
class SmallPool:
    """Improved DDPG's change 3, the recursive small experience pool (Hu et al. 2023, section 3.1;
    :mod:`invpend.agents.replay`): its switch and its sizes."""

    small_pool: bool = False
    """Improved DDPG change 3: the recursive small experience pool (section 3.1)."""
    pool_splits: int = 10
    """n: small pools per episode."""
    pool_capacity: int = 100_000
    """Transitions the effective pool holds."""
    pool_fraction: float = 0.25
    """rho: fraction of each minibatch drawn from the effective pool."""
    pool_history: int = 100_000
    """Scores kept for the running median (a ring once full)."""

    RANGES: ClassVar[dict] = {"pool_splits": whole_in(1, 10_000), "pool_capacity": whole_in(1, MAX_TRANSITIONS),
                              "pool_history": whole_in(1, MAX_TRANSITIONS),
                              "pool_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]")}


@dataclass(frozen=True)
class NStepReturns:
    """*Ours*, an option for every agent: n-step returns (:func:`invpend.agents.replay.replay_sample_n_step`)."""

    n_step: int = 1
    """*Ours*, an option: n-step returns (Sutton 1988; as in Rainbow and D4PG). Each target sums the next
    ``n_step`` rewards of the main pool, discounted, then bootstraps gamma^n times the value there; fewer rewards
    where the episode ends (or the pool's newest transition comes) first. Transitions drawn from the small pool
    stay one-step. 1: one-step targets (the paper's)."""

    RANGES: ClassVar[dict] = {"n_step": whole_in(1, 1000)}


@dataclass(frozen=True)
class LearnedModel:
    """*Ours*, an option for every agent: a learned model of the plant (:mod:`invpend.agents.model`)."""

    model_ensemble: int = 0
    """*Ours*, an option for every agent: a learned model of the plant (:mod:`invpend.agents.model`; MBPO's scheme,
    Janner et al. 2019) of this many MLPs, from which ``model_fraction`` of every minibatch is imagined. 0 (the
    paper's): no model."""
    model_fraction: float = 0.5
    """With a model: the fraction of each minibatch that is imagined (the rest is drawn from the pools)."""
    model_horizon: int = 1
    """With a model: imagined transitions are taken after up to this many model steps from a real observation."""
    model_lr: float = 1e-3
    """With a model: Adam's learning rate for its members."""
    model_hidden: tuple[int, ...] = (64, 64)
    """With a model: the widths of each member's hidden SiLU layers."""

    RANGES: ClassVar[dict] = {"model_lr": (positive, "positive"), "model_ensemble": whole_in(0, 100),
                              "model_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]"),
                              "model_horizon": whole_in(1, 100)}



@dataclass(frozen=True)
class AgentConfig(SmallPool, NStepReturns, LearnedModel):
    """The hyperparameters every agent reads, its sections' among them (:data:`SECTIONS`); an agent's dataclass adds
    its own (:func:`hyperparameters`). Defaults: the paper's Table 2 and the MathWorks example; each agent's
    dataclass's on top."""

    critic_lr: float = 1e-3
    """Adam learning rate of the critic(s) (Table 2)."""
    actor_lr: float = 5e-4
    """Adam learning rate of the actor (Table 2)."""
    grad_clip: float = 1.0
    """The gradient threshold (the example's GradientThreshold 1); how it applies is ``grad_clip_method``."""
    grad_clip_method: str = "per-parameter"
    """'per-parameter' (MATLAB's default GradientThresholdMethod "l2norm"): each weight matrix and each bias
    vector, of each critic on its own, is scaled down to L2 norm ``grad_clip`` if larger; 'global': the
    global norm of all gradients together (optax's ``clip_by_global_norm``, much stricter); 'none'."""
    l2_regularisation: float = 1e-4
    """L2 regularisation factor on the weights, biases excluded: ``l2 * W`` is added to each weight's
    gradient (MATLAB's default L2RegularizationFactor 1e-4). 0 switches it off."""
    init: str = "glorot"
    """Weight initialisation of every layer, biases zero: 'glorot' (uniform; MATLAB's default), 'lecun'
    (normal; flax's default) or 'torch' (PyTorch's layers' default range)."""
    critic_action: str = "newtons"
    """What the critic's action input is: 'newtons' (the force; the MathWorks example, whose actor ends in its
    scaling layer) or 'normalised' (the actor's output in [-1, 1])."""
    critic_action_bias: bool = False
    """Whether the critic's action path has a bias (the example: none; its bias learn rate is 0)."""
    critic_action_input: str = "second-layer"
    """Where the action enters the critic: 'second-layer' (the paper's separate action path, added before the
    second ReLU) or 'input' (concatenated with the observation: a plain MLP, as Stable-Baselines3's critic)."""
    critic_layer_norm: bool = False
    """*Ours*, an option: layer normalisation in the critics before each hidden ReLU (DroQ's and RLPD's), for
    ``updates_per_step`` above 1."""
    discount: float = 0.995
    """gamma (Table 2; the MathWorks example used 0.99)."""
    tau: float = 1e-3
    """Soft target update: target <- tau * online + (1 - tau) * target (Table 2)."""
    minibatch: int = 128
    """Transitions per gradient update."""
    replay_capacity: int = 1_000_000
    """Main pool capacity (FIFO)."""
    learning_starts: int = 128
    """Gradient updates begin once the main pool holds this many transitions (one minibatch)."""
    random_steps: int = 0
    """The first this many environment steps take uniformly random actions in [-1, 1] instead of the
    actor's (*ours*, an option; TD3's "start timesteps"). 0: the actor acts from the first step."""
    update_every: int = 1
    """A gradient update every this many environment steps (*ours*: 1; Table 2's undefined
    "update interval 100" can be set here)."""
    updates_per_step: int = 1
    """Gradient updates per environment step that updates (*ours*, an option; REDQ's and DroQ's
    "update-to-data ratio"): each draws its own minibatch."""
    terminal_value: float = 0.0
    """The value bootstrapped after the cart leaves the track. 0 (faithful): leaving is absorbing, and
    leaving within half a second beats never swinging up: the local optimum of ``docs/task.md``. *Ours*, an
    option: the value of hanging for ever, -0.1*5*pi^2/(1 - discount) (about -987 at 0.995), which
    makes leaving no better than never swinging up (:func:`hanging_value`)."""
    hidden: tuple[int, int] = (128, 200)
    """Widths of the two hidden layers of actor and critic (paper: 128, 200)."""
    past_commands: int = 0
    """*Ours*, an option: how many of the agent's own last commands (normalised, newest first) follow the five
    state features in its observation (:func:`invpend.envs.task.agent_observation`). Under an action delay the
    commands still in flight are part of the plant's state, and a controller knows what it commanded. 0 (the
    paper's): the five features alone."""

    RANGES: ClassVar[dict] = {
        **{name: (positive, "positive") for name in ("critic_lr", "actor_lr", "grad_clip", "update_every")},
        **{name: (non_negative, ">= 0") for name in ("random_steps", "learning_starts", "l2_regularisation")},
        "minibatch": whole_in(1, 65_536), "replay_capacity": whole_in(1, MAX_TRANSITIONS),
        "past_commands": whole_in(0, 100), "updates_per_step": whole_in(1, 100),
        "discount": (lambda v: 0 <= v < 1, "in [0, 1)"),
        "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
        "terminal_value": (math.isfinite, "finite"),
    }
    """The allowed range of each numeric field (a predicate and its words); each section and each agent's dataclass
    has its own."""
    CHOICES: ClassVar[dict] = {"grad_clip_method": ("per-parameter", "global", "none"),
                               "init": ("glorot", "lecun", "torch"), "critic_action": ("newtons", "normalised"),
                               "critic_action_input": ("second-layer", "input")}

    def __post_init__(self):
        layers = [c for c in reversed(type(self).__mro__) if dataclasses.is_dataclass(c)]
        check_fields(self, {k: v for c in layers for k, v in vars(c).get("RANGES", {}).items()},
                     {k: v for c in layers for k, v in vars(c).get("CHOICES", {}).items()})
        if not (isinstance(self.model_hidden, tuple) and 1 <= len(self.model_hidden) <= 8
                and all(is_whole(w, 1, MAX_WIDTH) for w in self.model_hidden)):
            raise InvalidValue(f"model_hidden must be 1 to 8 whole numbers from 1 to {MAX_WIDTH}, got "
                               f"{shown(self.model_hidden)}")
        if not (isinstance(self.hidden, tuple) and len(self.hidden) == 2
                and all(is_whole(w, 1, MAX_WIDTH) for w in self.hidden)):
            raise InvalidValue(f"hidden must be two whole numbers from 1 to {MAX_WIDTH} (the actor's and critics' two "
                               f"hidden layers), got {shown(self.hidden)}")
        if self.minibatch > self.replay_capacity:
            raise InvalidValue("minibatch must not exceed replay_capacity")

    @property
    def obs_dim(self) -> int:
        """Length of the agent's observation."""
        return OBS_DIM + self.past_commands

    @property
    def n_critics(self) -> int:
        """The critics: one (:class:`CriticsConfig` may have two)."""
        return 1

    @property
    def pool_draws(self) -> int:
        """Transitions of a minibatch drawn from the effective pool (0 without the small pool)."""
        return int(round(self.pool_fraction * self.minibatch)) if self.small_pool else 0

    def value(self, name: str) -> Any:
        """The hyperparameter ``name``: :class:`~invpend.errors.InvalidValue` if the agent has none of that name."""
        if name not in _names(type(self)):
            raise InvalidValue(f"{type(self).__name__} has no hyperparameter {name!r}")
        return getattr(self, name)

    @classmethod
    def for_agent(cls, agent: str, **values) -> AgentConfig:
        """Agent ``agent``'s configuration: its dataclass, with its defaults (for 'ddpg' all of :data:`IMPROVEMENTS`
        off, for 'improved-ddpg' all on), then ``values`` by name."""
        own_class = hyperparameters(agent)
        _refuse_unread(values, own_class, agent)
        return own_class(**values)

    @property
    def agent(self) -> str:
        """The agent this configuration is for: the one whose registration names its dataclass
        (:class:`~invpend.errors.InvalidValue` for the shared hyperparameters alone, which no agent is)."""
        for name, reg in AGENTS.items():
            if reg.hyperparameters == type(self).__name__:
                return name
        raise InvalidValue(f"{type(self).__name__} is no agent's configuration; give an agent's "
                           f"({', '.join(_OWN)}, or AgentConfig.for_agent(name))")

    def replace(self, **changes) -> AgentConfig:
        """A copy with some hyperparameters changed by name."""
        _refuse_unread(changes, type(self), None)
        return dataclasses.replace(self, **changes)

    def flat(self) -> dict[str, Any]:
        """Every hyperparameter by name, in the dataclass's order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def tables(self) -> dict[str, Any]:
        """The hyperparameters as a configuration file shows them: the shared ones, then a table each section
        (``[agent_config.pool]``) and one named by the agent's module for its own (``[agent_config.ddpg]``)."""
        values: dict[str, Any] = {name: getattr(self, name) for name in _declared(AgentConfig)}
        values |= {table: {name: getattr(self, name) for name in _declared(section)}
                   for table, section in SECTIONS.items()}
        own = [f.name for f in dataclasses.fields(self) if f.name not in SHARED]
        if own:
            values[own_table(type(self))] = {name: getattr(self, name) for name in own}
        return values


@dataclass(frozen=True)
class CriticsConfig(AgentConfig):
    """What an actor-critic agent's own hyperparameters hold of its critics: the base of DDPG's, TD3's and SAC's."""

    twin_critics: bool = False
    """Improved DDPG change 1: two critics, the target uses the smaller target value (Eq. 18). TD3 and SAC: on."""

    @property
    def n_critics(self) -> int:
        """Two with twin critics, else one."""
        return 2 if self.twin_critics else 1


@dataclass(frozen=True)
class DeterministicConfig(CriticsConfig):
    """The hyperparameters of a deterministic actor's agent (DDPG, improved DDPG, TD3) beside the shared ones
    (:class:`~invpend.agents.config.AgentConfig`): its critics (twin or one), its exploration noise and the smoothing
    of its target action."""

    target_smoothing: bool = False
    """Improved DDPG change 2: clipped Gaussian noise on the target action (Eq. 19). TD3: on."""
    noise: str = "ou"
    """Exploration noise on the actor's normalised action: 'ou' (the example's) or 'gaussian'."""
    ou_sigma: float = 0.4
    """OU sigma in N, added to the force as the example adds it (0.4 N; divided by the plant's force limit
    for the normalised action)."""
    ou_theta: float = 0.15
    """OU mean attraction constant."""
    sigma_decay: float = 1e-5
    """sigma is multiplied by (1 - sigma_decay) every environment step."""
    gaussian_sigma: float = 0.1
    """Std of Gaussian exploration noise, normalised units (*ours*)."""
    smoothing_sigma: float = 0.2
    """Target-policy smoothing noise std, normalised units (*ours*)."""
    smoothing_clip: float = 0.5
    """Target-policy smoothing noise clip c, normalised units (*ours*)."""

    RANGES: ClassVar[dict] = {name: (non_negative, ">= 0") for name in (
        "ou_sigma", "ou_theta", "sigma_decay", "gaussian_sigma", "smoothing_sigma", "smoothing_clip")}
    CHOICES: ClassVar[dict] = {"noise": ("ou", "gaussian")}


@dataclass(frozen=True)
class DDPGConfig(DeterministicConfig):
    """DDPG's and the improved DDPG's own hyperparameters (Lillicrap et al. 2016; Hu et al. 2023, section 3)."""

    target_update_every: int = 1
    """Soft target update every this many gradient updates (*ours*: 1; Table 2's undefined
    "target update frequency 10" can be set here)."""

    RANGES: ClassVar[dict] = {"target_update_every": (positive, "positive")}


@dataclass(frozen=True)
class ImprovedDDPGConfig(DDPGConfig):
    """The improved DDPG's hyperparameters (Hu et al. 2023, section 3): DDPG's with its three changes on."""

    twin_critics: bool = True
    """Change 1: two critics, the target uses the smaller target value (Eq. 18)."""
    target_smoothing: bool = True
    """Change 2: clipped Gaussian noise on the target action (Eq. 19)."""
    small_pool: bool = True
    """Change 3: the recursive small experience pool (section 3.1)."""


@dataclass(frozen=True)
class TD3Config(DeterministicConfig):
    """TD3's own hyperparameters: a deterministic actor's (its exploration, its target smoothing) and the delay."""

    twin_critics: bool = True
    """Two critics, the target uses the smaller target value (clipped double Q-learning)."""
    target_smoothing: bool = True
    """Clipped Gaussian noise on the target action (target policy smoothing)."""
    noise: str = "gaussian"
    """Exploration noise on the actor's normalised action: Gaussian, as TD3's paper has it ('ou' may be set)."""
    policy_delay: int = 2
    """The actor and the target networks are updated every this many critic updates."""

    RANGES: ClassVar[dict] = {"policy_delay": (whole_at_least(1), "a whole number >= 1")}


@dataclass(frozen=True)
class SACConfig(CriticsConfig):
    """SAC's own hyperparameters (Haarnoja et al. 2018): its critics (twin by default), the entropy's tuning and the
    targets' period."""

    twin_critics: bool = True
    """Two critics, the target uses the smaller target value (as SAC's second version has it)."""
    entropy_coefficient: float = 1.0
    """The entropy coefficient alpha at the start; it is then tuned automatically (Adam at ``actor_lr``) so that the
    policy's entropy approaches ``target_entropy`` (Stable-Baselines3's ``ent_coef="auto"``)."""
    target_entropy: float = -1.0
    """The entropy the tuning of alpha aims at (minus the action's dimension, SAC's default)."""
    target_update_every: int = 1
    """Soft target update every this many gradient updates."""

    RANGES: ClassVar[dict] = {"entropy_coefficient": (positive, "positive"),
                              "target_update_every": (positive, "positive"),
                              "target_entropy": (math.isfinite, "finite")}


def _names(cls) -> frozenset:
    return frozenset(f.name for f in dataclasses.fields(cls))


def _declared(cls) -> list[str]:
    """The fields ``cls`` itself declares (not those of the classes it is made of), in their order."""
    fields = {f.name for f in dataclasses.fields(cls)}
    return [name for name in vars(cls).get("__annotations__", {}) if name in fields]


SECTIONS = {"pool": SmallPool, "returns": NStepReturns, "model": LearnedModel}
"""The sections :class:`AgentConfig` is made of, by the name of their table in a configuration file."""
SHARED = _names(AgentConfig)
"""The hyperparameters every agent reads (its sections' among them), by name."""


def hyperparameters(agent: str) -> type:
    """The dataclass of agent ``agent``'s configuration (its registration names it)."""
    return _OWN[registration(agent).hyperparameters]


_OWN = {cls.__name__: cls for cls in (DDPGConfig, ImprovedDDPGConfig, TD3Config, SACConfig)}


def own_table(own_class: type) -> str:
    """The name of the table that holds an agent's own hyperparameters in a configuration file: its agent's module's
    (``ddpg`` for DDPG and the improved DDPG, ``td3``, ``sac``)."""
    return next(reg.module for reg in AGENTS.values() if reg.hyperparameters == own_class.__name__)


def other_agents_names() -> frozenset:
    """Every agent's own hyperparameters by name (the shared ones not among them)."""
    return frozenset().union(*(_names(hyperparameters(a)) for a in AGENTS)) - SHARED


def default_of(name: str):
    """The default of an agent's own hyperparameter ``name`` (in the first dataclass that defines it)."""
    for a in AGENTS:
        for f in dataclasses.fields(hyperparameters(a)):
            if f.name == name:
                return f.default
    raise KeyError(name)


def _readers(name: str) -> list[str]:
    return [a for a in AGENTS if name in _names(hyperparameters(a))]


def _refuse_unread(values: dict, own_class: type, agent: str | None) -> None:
    """Refuse a name ``own_class`` does not have, naming the agents that read it."""
    mine = _names(own_class)
    for name in values:
        if name in mine:
            continue
        users = _readers(name)
        if not users:
            raise InvalidValue(f"unknown hyperparameter {name!r}")
        agent = agent or " or ".join(a for a in AGENTS if hyperparameters(a) is own_class) or "of the shared ones"
        raise InvalidValue(f"agent_config.{name} does not apply to agent {agent} (it is read by {', '.join(users)})")


def hanging_value(discount: float, task=None) -> float:
    """The discounted value of hanging at rest for ever under the Eq. 20 reward."""
    task = task or TaskConfig()
    return -task.reward_scale * task.theta_weight * math.pi**2 / (1.0 - discount)


def applies(agent: str, name: str) -> bool:
    """Whether agent ``agent`` reads the hyperparameter ``name`` (shared, or its own)."""
    return name in SHARED or name in _names(hyperparameters(agent))


def carried_to(agent: str, cfg: AgentConfig) -> AgentConfig:
    """Agent ``agent``'s configuration with the values of ``cfg`` (another agent's) that it reads and whose defaults
    the two dataclasses share; the rest at ``agent``'s defaults, which belong to the agent (its switches, its
    noise)."""
    own_class = hyperparameters(agent)
    if type(cfg) is own_class:
        return cfg
    theirs = {f.name: f.default for f in dataclasses.fields(cfg)}
    return own_class(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(own_class)
                        if f.name in theirs and theirs[f.name] == f.default})
