"""Named training recipes: the paper's (the default) and ours that solves the swing-up fast.

- ``paper``: the paper's and the MathWorks example's hyperparameters (Table 2), training episodes
  from hanging. Measured here it does not leave the local optimum of ``docs/task.md`` (driving off the track
  within half a second) within 200 episodes on any of 5 seeds: OU noise of 0.4 N explores too little, and
  leaving the track is worth more than hanging to a critic that has never seen a swing-up. Given 1000
  episodes seed 0 got out: DDPG solved at episode 398, improved DDPG at 898.
- ``fast`` (*ours*): four changes, each a plain configuration value:
  1. ``terminal_value`` = the value of hanging for ever (about -987): leaving the track is no longer
     better than never swinging up, which removes the local optimum;
  2. ``initial = "anywhere"``: training episodes start at rest at a uniformly random angle, so the
     agent meets the upright region from the first episodes (the success check still starts hanging);
  3. ``random_steps = 1250``: one episode's worth of uniformly random actions first, to fill the pool;
  4. Gaussian exploration noise of 0.2 (3 N) and tau = 5e-3, so values propagate within tens of episodes.

  It also scores the policy on the validation suite every 5 episodes (``eval_every``) and keeps the best.
- ``efficient`` (*ours*): the fast preset with the track's ends guarded in the training episodes
  (``track_guard``, :mod:`invpend.envs.guard`: a rig's software limit, full force toward the centre where the cart
  could no longer stop) and hidden layers of 64 and 64 (:data:`EFFICIENT`), measured lever by lever by
  ``bench/efficient_recipe.py``. The guard is the lever that counts for the episodes: without it most early
  training episodes end within about 130 steps, when random or early commands drive the cart off; with it they
  run their full 25 s. Measured over 20 seeds with the paper's layers, the guard took SAC from a median of 30
  episodes to success to 8.5 and improved DDPG from 23.5 to 9.5. The smaller layers are the lever for the wall
  time: about a sixth of the arithmetic per update and no more episodes. Over 20 seeds improved DDPG needs a
  median of 7.5 episodes to success and SAC 8.0; pinned to one core their median seeds reach it 16.6 s and 14.4 s
  after the start (``docs/benchmarks.md``). TD3, whose actor learns every second update, also takes 2 updates
  per step (:data:`EFFICIENT_TD3`), and DDPG layer-normalised critics (:data:`EFFICIENT_DDPG`). A run stops at its
  first controller (the validation suite held): over 20 seeds improved DDPG needs a median of 12.0 [10.0-17.5]
  episodes, TD3 14.0, SAC 15.0 and DDPG 18.5, each agent on 20 of 20 seeds within 100 episodes. More updates per
  step cut SAC's episodes further (4 with layer-normalised critics: 4.0 over 20 seeds with the paper's layers) at
  six times the wall time.
- ``hardware`` (*ours*): the fast preset on plants drawn afresh each episode from :data:`HARDWARE`, the
  plant's variations and every effect of a real rig together (actuator lag and dead zone, dry friction,
  encoders, so that the agent sees estimated velocities, sensor noise and a delay), observing its last
  :data:`HARDWARE_PAST_COMMANDS` commands, and keeping the policy that scores best on the validation suite
  over the nominal plant and plants drawn from those ranges, scored after every episode
  (:data:`HARDWARE_EVAL_EVERY`) until :data:`HARDWARE_PATIENCE` pass without a better score. The drawn plants
  begin at the first behavioural success (:data:`HARDWARE_RANDOMIZE_FROM`): the swing-up is learnt on the
  nominal plant first.
"""

from __future__ import annotations

from invpend.agents import IMPROVEMENTS
from invpend.agents.config import AgentConfig, applies, hanging_value
from invpend.errors import InvalidValue
from invpend.training.config import TrainConfig

PRESETS = ("paper", "fast", "efficient", "hardware")
EFFICIENT = {"hidden": (64, 64)}
"""What the efficient preset changes in the agent's configuration on top of the fast one (it also guards the
track): hidden layers of 64 and 64 for actor and critic, where the paper's are 128 and 200."""
EFFICIENT_TD3 = {"updates_per_step": 2}
"""... and for TD3, whose actor and targets learn every second update, 2 updates per step: with one its median
over 10 seeds was 13 episodes to success, with two 8.5 (``docs/benchmarks.md``)."""


EFFICIENT_DDPG = {"critic_layer_norm": True}
"""... and for DDPG, whose single critic overestimates, layer-normalised critics: without them 3 of 20 seeds lost a
near-controller and collapsed (rewards of a spinning pole) and reached none in 100 episodes; with them 20 of 20 did,
a median of 18.5 [15.5-20.0] episodes to a controller against 19.5 [12.0-26.5] (``bench/episodes_to_controller.py``,
``docs/benchmarks.md``)."""


def efficient_changes(agent: str) -> dict:
    """What the efficient preset changes in agent ``agent``'s configuration on top of the fast preset."""
    own: dict[str, dict] = {"td3": EFFICIENT_TD3, "ddpg": EFFICIENT_DDPG}
    return {**EFFICIENT, **own.get(agent, {})}


HARDWARE = ("pole_mass=0.5x:2x", "cart_friction=0:6x", "pivot_friction=0:0.005", "coulomb_friction=0:1",
            "actuator_lag=0:0.05", "force_deadband=0:1", "x_resolution=0:1e-4", "theta_counts=1024:4096",
            "obs_noise=0:0.005", "action_delay=0:1")
"""The ranges the hardware preset draws each training episode's plant from: the robustness grids' plants and
the effects of real rigs (``docs/task.md``), all at once."""
HARDWARE_PAST_COMMANDS = 3
"""The hardware agent observes its last this many commands: the delay's and enough of the lagged actuator's
history that its force is observable."""
HARDWARE_RANDOMIZE_FROM = "success"
"""A curriculum: the hardware agent learns the swing-up on the nominal plant (observing through encoders and its
past commands as it will on the rig), and trains on drawn plants from its first behavioural success on. Measured
(improved DDPG, seeds 0-9, ``docs/benchmarks.md``): its policies held every effect of a rig together in invpend
and in MuJoCo on 10 of 10 seeds, against 6 of 10 with drawn plants from the first episode, and their best
validation scores rose from a median of 30 to 38 of 45 held."""
HARDWARE_EVAL_EVERY = 1
"""The hardware agent is scored on the validation suite after every episode: on drawn plants the score swings
from one episode to the next (SAC, seed 0: 37, 27, 28, 11, 14, 35, 37, 35, 45, 0 of 45 over episodes 26-35),
and the kept policy is the best of them."""
HARDWARE_PATIENCE = 50
"""... and trains on until this many evaluations (episodes) pass without a better score."""


def apply_preset(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` with the recipe ``name`` applied on top (the agent's switches are left as they are; of the recipe's
    hyperparameters, those the agent reads)."""
    if name == "paper":
        return cfg
    if name == "fast":
        values = {"terminal_value": round(hanging_value(cfg.agent_config.discount, cfg.task), 3),
                  "random_steps": cfg.episode_steps, "noise": "gaussian", "gaussian_sigma": 0.2, "tau": 5e-3}
        ac = cfg.agent_config.replace(**{k: v for k, v in values.items() if applies(cfg.agent, k)})
        return cfg.replace(agent_config=ac, initial="anywhere", eval_every=5)
    if name == "efficient":
        fast = apply_preset(cfg, "fast")
        return fast.replace(agent_config=fast.agent_config.replace(**efficient_changes(cfg.agent)), track_guard=True)
    if name == "hardware":
        fast = apply_preset(cfg, "fast")
        return fast.replace(randomize=HARDWARE, randomize_from=HARDWARE_RANDOMIZE_FROM, validate_on="randomised",
                            stop="first-success",
                            eval_every=HARDWARE_EVAL_EVERY, patience=HARDWARE_PATIENCE,
                            agent_config=fast.agent_config.replace(past_commands=HARDWARE_PAST_COMMANDS))
    raise InvalidValue(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")


def identify(cfg: TrainConfig) -> str:
    """The name of the preset ``cfg`` was made with ('custom' if none matches): the agent's hyperparameters
    and the training start as the preset sets them, the improved agent's switches as they are."""
    for name in PRESETS:
        switches = {k: cfg.agent_config.value(k) for k in IMPROVEMENTS if applies(cfg.agent, k)}
        base = TrainConfig(agent_config=AgentConfig.for_agent(cfg.agent, **switches))
        ref = apply_preset(base, name)
        if ref.agent_config == cfg.agent_config and ref.initial == cfg.initial and ref.warmup == cfg.warmup and (
                ref.track_guard == cfg.track_guard) and (
                not ref.randomize or ref.randomize == cfg.randomize):
            return name
    return "custom"
