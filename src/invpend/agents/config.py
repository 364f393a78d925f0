"""The hyperparameters every agent shares (:class:`AgentConfig`), which hold each agent's own, and the rules that
check them.

An agent's own hyperparameters are a frozen dataclass of its module (``DDPGConfig``, ``TD3Config``,
``SACConfig``; named by its registration, :data:`invpend.agents.AGENTS`), held as :attr:`AgentConfig.own` and
read there (``cfg.own.noise``). The configuration file and the command line see both as one table,
``[agent_config]``: :meth:`AgentConfig.flat`, :meth:`AgentConfig.value`, :meth:`AgentConfig.replace` and
:meth:`AgentConfig.for_agent` route each name to the dataclass that defines it, and a name that belongs to another
agent is refused with one line that says who reads it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from invpend.agents import AGENTS, IMPROVEMENTS, hyperparameters, registration
from invpend.agents.checks import (
    MAX_TRANSITIONS,
    MAX_WIDTH,
    check_fields,
    non_negative,
    positive,
    whole_at_least,
    whole_in,
)
from invpend.envs.task import OBS_DIM, TaskConfig
from invpend.errors import InvalidValue, is_whole, shown

__all__ = ["SECTIONS", "AgentConfig", "LearnedModel", "NStepReturns", "SmallPool", "applies", "check_applies",
           "check_fields", "default_of", "hanging_value", "non_negative", "other_agents_names", "own_table", "positive",
           "whole_at_least", "with_own"]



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

    def __post_init__(self):
        check_fields(self, {"pool_splits": whole_in(1, 10_000), "pool_capacity": whole_in(1, MAX_TRANSITIONS),
                            "pool_history": whole_in(1, MAX_TRANSITIONS),
                            "pool_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]")})


@dataclass(frozen=True)
class NStepReturns:
    """*Ours*, an option for every agent: n-step returns (:func:`invpend.agents.replay.replay_sample_n_step`)."""

    n_step: int = 1
    """*Ours*, an option: n-step returns (Sutton 1988; as in Rainbow and D4PG). Each target sums the next
    ``n_step`` rewards of the main pool, discounted, then bootstraps gamma^n times the value there; fewer rewards
    where the episode ends (or the pool's newest transition comes) first. Transitions drawn from the small pool
    stay one-step. 1: one-step targets (the paper's)."""

    def __post_init__(self):
        check_fields(self, {"n_step": whole_in(1, 1000)})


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

    def __post_init__(self):
        check_fields(self, {"model_lr": (positive, "positive"), "model_ensemble": whole_in(0, 100),
                            "model_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]"),
                            "model_horizon": whole_in(1, 100)})
        if not (isinstance(self.model_hidden, tuple) and 1 <= len(self.model_hidden) <= 8
                and all(is_whole(w, 1, MAX_WIDTH) for w in self.model_hidden)):
            raise InvalidValue(f"model_hidden must be 1 to 8 whole numbers from 1 to {MAX_WIDTH}, got "
                               f"{shown(self.model_hidden)}")


@dataclass(frozen=True)
class AgentConfig:
    """The hyperparameters every agent reads, and the agent's own (:attr:`own`). Defaults: the paper's Table 2 and
    the MathWorks example; each agent's own defaults on top (:data:`invpend.agents.AGENTS`)."""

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
    pool: SmallPool = field(default_factory=SmallPool)
    """The small experience pool (:class:`SmallPool`): improved DDPG's change 3, off by default."""
    returns: NStepReturns = field(default_factory=NStepReturns)
    """n-step returns (:class:`NStepReturns`): one-step by default, the paper's."""
    model: LearnedModel = field(default_factory=LearnedModel)
    """A learned model of the plant (:class:`LearnedModel`): none by default, the paper's."""
    past_commands: int = 0
    """*Ours*, an option: how many of the agent's own last commands (normalised, newest first) follow the five
    state features in its observation (:func:`invpend.envs.task.agent_observation`). Under an action delay the
    commands still in flight are part of the plant's state, and a controller knows what it commanded. 0 (the
    paper's): the five features alone."""
    own: Any = None
    """The agent's own hyperparameters, its module's dataclass (``DDPGConfig``, ``TD3Config``, ``SACConfig``);
    None until :meth:`for_agent` or a :class:`~invpend.training.config.TrainConfig` gives its agent's defaults."""

    def __post_init__(self):
        check_fields(self, _RANGES, _CHOICES)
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
        """Two with twin critics (the agent's own: :class:`~invpend.agents.actor_critic.CriticsConfig`), else one."""
        return 2 if self.own is not None and self.own.twin_critics else 1

    @property
    def pool_draws(self) -> int:
        """Transitions of a minibatch drawn from the effective pool (0 without the small pool)."""
        return int(round(self.pool.pool_fraction * self.minibatch)) if self.pool.small_pool else 0

    def value(self, name: str) -> Any:
        """The hyperparameter ``name``, shared or the agent's own (:meth:`flat`'s), read by its name as the
        configuration file and the command line name it."""
        values = self.flat()
        if name not in values:
            owner = type(self.own).__name__ if self.own else "AgentConfig"
            raise InvalidValue(f"{owner} has no hyperparameter {name!r}")
        return values[name]

    @classmethod
    def for_agent(cls, agent: str, **overrides) -> AgentConfig:
        """Agent ``agent``'s defaults (its registration's; for 'ddpg' all of :data:`IMPROVEMENTS` off, for
        'improved-ddpg' all on), then ``overrides``, shared or its own by name."""
        values = {**{k: False for k in IMPROVEMENTS if applies(agent, k)}, **registration(agent).defaults,
                  **overrides}
        own_class = hyperparameters(agent)
        _refuse_others(values, own_class, agent)
        top, sections, own = _routed(values, own_class)
        return cls(**top, **{name: SECTIONS[name](**v) for name, v in sections.items()}, own=own_class(**own))

    def replace(self, **changes) -> AgentConfig:
        """A copy with some hyperparameters changed, shared, a section's or the agent's own, by name."""
        own_class = type(self.own) if self.own is not None else None
        _refuse_others(changes, own_class, None)
        top, sections, own = _routed(changes, own_class)
        top |= {name: dataclasses.replace(getattr(self, name), **v) for name, v in sections.items()}
        if own:
            top["own"] = dataclasses.replace(self.own, **own)
        return dataclasses.replace(self, **top)

    def flat(self) -> dict[str, Any]:
        """Every hyperparameter by name: the shared ones, its sections' (:data:`SECTIONS`), then the agent's own."""
        values = self._shared()
        for name in SECTIONS:
            values |= _values(getattr(self, name))
        return values | ({} if self.own is None else _values(self.own))

    def _shared(self) -> dict[str, Any]:
        """The hyperparameters every agent reads that are not in a section, by name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name != "own" and f.name not in SECTIONS}

    def tables(self) -> dict[str, Any]:
        """The hyperparameters as a configuration file shows them: the shared ones, then one table a section and
        one named by the agent's module for its own (``[agent_config.ddpg]``)."""
        values: dict[str, Any] = self._shared()
        values |= {name: _values(getattr(self, name)) for name in SECTIONS}
        if self.own is not None:
            values[own_table(type(self.own))] = _values(self.own)
        return values


def _values(section: Any) -> dict[str, Any]:
    return {f.name: getattr(section, f.name) for f in dataclasses.fields(section)}


def _routed(values: dict, own_class) -> tuple[dict, dict, dict]:
    """``values`` by name split into (AgentConfig's own fields, each section's, the agent's own dataclass's)."""
    mine = _names(own_class) if own_class else frozenset()
    top: dict = {}
    sections: dict = {}
    own: dict = {}
    for name, value in values.items():
        section = next((s for s, cls in SECTIONS.items() if name in _names(cls)), None)
        if name in mine:
            own[name] = value
        elif section is not None:
            sections.setdefault(section, {})[name] = value
        else:
            top[name] = value
    return top, sections, own


def _names(cls) -> frozenset:
    return frozenset(f.name for f in dataclasses.fields(cls))


SECTIONS = {"pool": SmallPool, "returns": NStepReturns, "model": LearnedModel}
"""The sections of :class:`AgentConfig`, each a dataclass of its own: the field that holds it, and its class."""
SHARED = frozenset(f.name for f in dataclasses.fields(AgentConfig) if f.name != "own" and f.name not in SECTIONS
                   ) | frozenset().union(*(_names(cls) for cls in SECTIONS.values()))
"""The hyperparameters every agent reads (its sections' among them), by name."""


def own_table(own_class: type) -> str:
    """The name of the table that holds an agent's own hyperparameters in a configuration file: its agent's module's
    (``ddpg`` for DDPG and the improved DDPG, ``td3``, ``sac``)."""
    return next(reg.module for reg in AGENTS.values() if reg.hyperparameters == own_class.__name__)


def other_agents_names() -> frozenset:
    """Every agent's own hyperparameters by name."""
    return frozenset().union(*(_names(hyperparameters(a)) for a in AGENTS))


def default_of(name: str):
    """The default of an agent's own hyperparameter ``name`` (in the first dataclass that defines it)."""
    for a in AGENTS:
        for f in dataclasses.fields(hyperparameters(a)):
            if f.name == name:
                return f.default
    raise KeyError(name)


def _readers(name: str) -> list[str]:
    return [a for a in AGENTS if name in SHARED or name in _names(hyperparameters(a))]


def _refuse_others(values: dict, own_class, agent: str | None) -> None:
    """Refuse a name that is neither shared nor ``own_class``'s, naming the agents that read it."""
    mine = _names(own_class) if own_class else frozenset()
    for name in values:
        if name in SHARED or name in mine or name == "own":
            continue
        users = _readers(name)
        if not users:
            raise InvalidValue(f"unknown hyperparameter {name!r}")
        agent = agent or " or ".join(a for a in AGENTS if own_class is not None and hyperparameters(a) is own_class)
        raise InvalidValue(f"agent_config.{name} does not apply to agent {agent} (it is read by {', '.join(users)})")


_RANGES = {
    **{name: (positive, "positive") for name in ("critic_lr", "actor_lr", "grad_clip", "update_every")},
    **{name: (non_negative, ">= 0") for name in ("random_steps", "learning_starts", "l2_regularisation")},
    "minibatch": whole_in(1, 65_536), "replay_capacity": whole_in(1, MAX_TRANSITIONS),
    "past_commands": whole_in(0, 100), "updates_per_step": whole_in(1, 100),
    "discount": (lambda v: 0 <= v < 1, "in [0, 1)"),
    "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "terminal_value": (math.isfinite, "finite"),
}
"""The allowed range of each numeric field of :class:`AgentConfig` (a predicate and its words)."""
_CHOICES = {"grad_clip_method": ("per-parameter", "global", "none"),
            "init": ("glorot", "lecun", "torch"), "critic_action": ("newtons", "normalised"),
            "critic_action_input": ("second-layer", "input")}


def hanging_value(discount: float, task=None) -> float:
    """The discounted value of hanging at rest for ever under the Eq. 20 reward."""
    task = task or TaskConfig()
    return -task.reward_scale * task.theta_weight * math.pi**2 / (1.0 - discount)


def applies(agent: str, name: str) -> bool:
    """Whether agent ``agent`` reads the hyperparameter ``name`` (shared, or its own)."""
    return name in SHARED or name in _names(hyperparameters(agent))


def with_own(agent: str, cfg: AgentConfig) -> AgentConfig:
    """``cfg`` with agent ``agent``'s own hyperparameters: its dataclass's defaults where ``cfg`` has none; where
    ``cfg`` holds another agent's, the values of the names both read, as long as the others keep their defaults
    (:class:`~invpend.errors.InvalidValue` naming one that does not)."""
    own_class = hyperparameters(agent)
    if type(cfg.own) is own_class:
        return cfg
    if cfg.own is None:
        return cfg.replace(own=own_class())
    mine, carried = _names(own_class), {}
    for f in dataclasses.fields(cfg.own):
        value = getattr(cfg.own, f.name)
        if f.name in mine:
            carried[f.name] = value
        elif value != f.default:
            raise InvalidValue(f"agent_config.{f.name} does not apply to agent {agent} "
                               f"(it is read by {', '.join(_readers(f.name))})")
    return cfg.replace(own=own_class(**carried))


def check_applies(agent: str, cfg: AgentConfig) -> None:
    """:class:`~invpend.errors.InvalidValue` if ``cfg`` holds another agent's own hyperparameters, one of them set."""
    with_own(agent, cfg)
