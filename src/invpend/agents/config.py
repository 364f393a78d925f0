"""The hyperparameters of every agent, one frozen dataclass (:class:`AgentConfig`), and the rules that check them.

Most fields are shared; the registration of each agent (:data:`invpend.agents.AGENTS`) gives its defaults and
names the fields it does not read, which :func:`check_applies` turns into an error when they are set.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from invpend.agents import AGENTS, IMPROVEMENTS, registration
from invpend.envs.task import OBS_DIM, TaskConfig
from invpend.errors import InvalidValue

__all__ = ["AgentConfig", "applies", "check_applies", "hanging_value"]


@dataclass(frozen=True)
class AgentConfig:
    """Hyperparameters of every agent. Defaults: the paper's Table 2 and the MathWorks example; each agent's own
    defaults on top (:data:`invpend.agents.AGENTS`)."""

    twin_critics: bool = False
    """Improved DDPG change 1: two critics, the target uses the smaller target value (Eq. 18). TD3 and SAC: on."""
    target_smoothing: bool = False
    """Improved DDPG change 2: clipped Gaussian noise on the target action (Eq. 19)."""
    small_pool: bool = False
    """Improved DDPG change 3: the recursive small experience pool (section 3.1)."""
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
    target_update_every: int = 1
    """Soft target update every this many gradient updates (*ours*: 1; Table 2's undefined
    "target update frequency 10" can be set here)."""
    updates_per_step: int = 1
    """Gradient updates per environment step that updates (*ours*, an option; REDQ's and DroQ's
    "update-to-data ratio"): each draws its own minibatch."""
    n_step: int = 1
    """*Ours*, an option: n-step returns (Sutton 1988; as in Rainbow and D4PG). Each target sums the next
    ``n_step`` rewards of the main pool, discounted, then bootstraps gamma^n times the value there; fewer rewards
    where the episode ends (or the pool's newest transition comes) first. Transitions drawn from the small pool
    stay one-step. 1: one-step targets (the paper's)."""
    policy_delay: int = 2
    """TD3: the actor and the target networks are updated every this many critic updates."""
    entropy_coefficient: float = 1.0
    """SAC: the entropy coefficient alpha at the start; it is then tuned automatically (Adam at ``actor_lr``) so
    that the policy's entropy approaches ``target_entropy`` (Stable-Baselines3's ``ent_coef="auto"``)."""
    target_entropy: float = -1.0
    """SAC: the entropy the tuning of alpha aims at (minus the action's dimension, SAC's default)."""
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
    pool_splits: int = 10
    """n: small pools per episode."""
    pool_capacity: int = 100_000
    """Transitions the effective pool holds."""
    pool_fraction: float = 0.25
    """rho: fraction of each minibatch drawn from the effective pool."""
    pool_history: int = 100_000
    """Scores kept for the running median (a ring once full)."""
    terminal_value: float = 0.0
    """The value bootstrapped after the cart leaves the track. 0 (faithful): leaving is absorbing, and
    leaving within half a second beats never swinging up: the local optimum of ``docs/task.md``. *Ours*, an
    option: the value of hanging for ever, -0.1*5*pi^2/(1 - discount) (about -987 at 0.995), which
    makes leaving no better than never swinging up (:func:`hanging_value`)."""
    hidden: tuple[int, int] = (128, 200)
    """Widths of the two hidden layers of actor and critic (paper: 128, 200)."""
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
    past_commands: int = 0
    """*Ours*, an option: how many of the agent's own last commands (normalised, newest first) follow the five
    state features in its observation (:func:`invpend.envs.task.agent_observation`). Under an action delay the
    commands still in flight are part of the plant's state, and a controller knows what it commanded. 0 (the
    paper's): the five features alone."""

    def __post_init__(self):
        for name, (ok, rule) in _RANGES.items():
            if not ok(getattr(self, name)):
                raise InvalidValue(f"{name} must be {rule}, got {getattr(self, name)!r}")
        for name, choices in _CHOICES.items():
            if getattr(self, name) not in choices:
                options = ", ".join(map(repr, choices))
                raise InvalidValue(f"{name} must be one of {options}, got {getattr(self, name)!r}")
        if not (isinstance(self.model_hidden, tuple) and self.model_hidden
                and all(isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in self.model_hidden)):
            raise InvalidValue(f"model_hidden must be a list of whole numbers >= 1, got {self.model_hidden!r}")
        if self.minibatch > self.replay_capacity:
            raise InvalidValue("minibatch must not exceed replay_capacity")

    @property
    def obs_dim(self) -> int:
        """Length of the agent's observation."""
        return OBS_DIM + self.past_commands

    @property
    def n_critics(self) -> int:
        return 2 if self.twin_critics else 1

    @property
    def pool_draws(self) -> int:
        """Transitions of a minibatch drawn from the effective pool (0 without the small pool)."""
        return int(round(self.pool_fraction * self.minibatch)) if self.small_pool else 0

    @classmethod
    def for_agent(cls, agent: str, **overrides) -> AgentConfig:
        """Agent ``agent``'s defaults (its registration's; for 'ddpg' all of :data:`IMPROVEMENTS` off, for
        'improved-ddpg' all on), then ``overrides``."""
        return cls(**{**dict.fromkeys(IMPROVEMENTS, False), **registration(agent).defaults, **overrides})

    def replace(self, **changes) -> AgentConfig:
        return dataclasses.replace(self, **changes)


def _positive(v):
    return v > 0


def _non_negative(v):
    return v >= 0


def _whole_at_least(low: int):
    return lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= low


_RANGES = {
    **{name: (_positive, "positive") for name in (
        "critic_lr", "actor_lr", "grad_clip", "minibatch", "replay_capacity", "update_every", "target_update_every",
        "pool_splits", "pool_capacity", "pool_history", "entropy_coefficient", "model_lr")},
    **{name: (_non_negative, ">= 0") for name in (
        "ou_sigma", "ou_theta", "sigma_decay", "gaussian_sigma", "smoothing_sigma", "smoothing_clip", "random_steps",
        "learning_starts", "l2_regularisation")},
    **{name: (_whole_at_least(0), "a whole number >= 0") for name in ("past_commands", "model_ensemble")},
    "model_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    **{name: (_whole_at_least(1), "a whole number >= 1")
       for name in ("updates_per_step", "policy_delay", "n_step", "model_horizon")},
    "target_entropy": (math.isfinite, "finite"),
    "discount": (lambda v: 0 <= v < 1, "in [0, 1)"),
    "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "pool_fraction": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "terminal_value": (math.isfinite, "finite"),
}
"""The allowed range of each numeric field of :class:`AgentConfig` (a predicate and its words)."""
_CHOICES = {"noise": ("ou", "gaussian"), "grad_clip_method": ("per-parameter", "global", "none"),
            "init": ("glorot", "lecun", "torch"), "critic_action": ("newtons", "normalised"),
            "critic_action_input": ("second-layer", "input")}


def hanging_value(discount: float, task=None) -> float:
    """The discounted value of hanging at rest for ever under the Eq. 20 reward."""
    task = task or TaskConfig()
    return -task.reward_scale * task.theta_weight * math.pi**2 / (1.0 - discount)


def applies(agent: str, name: str) -> bool:
    """Whether agent ``agent`` reads the :class:`AgentConfig` field ``name``."""
    return name not in registration(agent).ignores


def check_applies(agent: str, cfg: AgentConfig) -> None:
    """:class:`~invpend.errors.InvalidValue` if ``cfg`` sets a field that agent ``agent`` does not read (one
    that differs from the dataclass's default)."""
    for f in dataclasses.fields(AgentConfig):
        if not applies(agent, f.name) and getattr(cfg, f.name) != f.default:
            users = ", ".join(a for a in AGENTS if applies(a, f.name))
            raise InvalidValue(f"agent_config.{f.name} does not apply to agent {agent} (it is read by {users})")
