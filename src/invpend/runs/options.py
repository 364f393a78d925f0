"""The settings of a new run that ``invpend train`` takes as flags, declared once (:data:`TRAIN_OPTIONS`): the
parser adds a flag for each, ``--resume`` refuses each but the budget, and :func:`run_config` builds the run's
configuration from them as :func:`~invpend.runs.runner.make_config` does from Python (both through
:func:`~invpend.runs.config_file.resolve`; the configuration file reads the same fields of
:class:`~invpend.training.config.TrainConfig` and :class:`~invpend.agents.config.AgentConfig`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from invpend.agents import AGENTS, IMPROVEMENTS
from invpend.runs.config_file import agent_of, resolve
from invpend.training.config import TrainConfig

__all__ = ["LAYERS", "TRAIN_OPTIONS", "VALUES", "RunOption", "run_config"]

LAYERS = ("base", "place", "run", "agent")
"""Where a setting goes: what the configuration starts from (the agent, its preset, a configuration file, a rig
file), where the run goes (its seeds, its folder), a field of :class:`~invpend.training.config.TrainConfig`, or a
hyperparameter of the agent's (:meth:`~invpend.agents.config.AgentConfig.replace`)."""
VALUES = ("text", "count", "positive", "switch", "ranges", "seeds")
"""What a setting takes on the command line: text, a whole number >= 0, one >= 1, on or off (``--x``/``--no-x``), a
repeatable ``NAME=LO:HI``, or comma-separated seeds."""


@dataclass(frozen=True)
class RunOption:
    """One setting of a new run, as the command line takes it."""

    name: str
    """Its name in the configuration (``max_episodes``); its flag is the name with dashes unless :attr:`flag`."""
    layer: str
    """Where it goes (:data:`LAYERS`)."""
    value: str
    """What it takes (:data:`VALUES`)."""
    help: str
    """The flag's help."""
    metavar: str | None = None
    """The flag's value as its help names it."""
    flag: str = ""
    """The flag, where it is not ``--`` and the name with dashes (``--validate-range`` for ``validate_ranges``)."""
    extends_a_resume: bool = False
    """``--resume`` takes it (the episode budget, which a resumed run may extend); every other is refused there."""

    @property
    def flag_name(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")


_PRESETS_HELP = (
    "paper (default, so that a run that names no preset is the paper's experiment, which this project reproduces: "
    "about 400 episodes, tens of minutes; a first try wants --preset efficient): the paper's hyperparameters; fast: "
    "ours, solves in tens of episodes; efficient: ours, the fast preset with the track's ends guarded and hidden "
    "layers of 64 and 64: solves in about eight episodes (median), in seconds; hardware: ours, the fast preset on "
    "plants drawn from every effect of a real rig at once, observing its last 3 commands, validated on drawn plants "
    "after every episode")

TRAIN_OPTIONS: tuple[RunOption, ...] = (
    RunOption("agent", "base", "text", "; ".join(f"{name}: {r.summary}" for name, r in AGENTS.items())
              + " (default improved-ddpg)"),
    RunOption("preset", "base", "text", _PRESETS_HELP),
    RunOption("seed", "run", "count", "one seed (default 0)"),
    RunOption("seeds", "place", "seeds", "several seeds, in parallel, into DIR/seed-N", "A,B,C"),
    RunOption("out", "place", "text", "run folder (default runs/AGENT); must be new or empty", "DIR"),
    RunOption("max_episodes", "run", "positive", "default 500", extends_a_resume=True),
    RunOption("total_steps", "run", "positive", "also stop once the run's environment steps reach N, after the "
              "episode under way (SB3's total_timesteps; default: none)", "N"),
    RunOption("stop", "run", "text", "controller (default): the first policy that holds the validation suite's starts "
              "and pushes; first-success: the first behavioural success from hanging (the paper's comparison; "
              "--preset hardware's, with its patience); paper: the paper's average-reward criterion; none: all "
              "episodes"),
    RunOption("eval_every", "run", "count", "also score the policy on the validation suite every K episodes (it is "
              "scored after every successful one) and keep the best as policy.npz (default 5 with --preset fast or "
              "efficient, 1 with hardware, else 0)", "K"),
    RunOption("patience", "run", "count", "stop N evaluations after the first controller (with --stop first-success: "
              "the first success) without a better rank (default 50 with --preset hardware, else 0: stop there)",
              "N"),
    RunOption("checkpoint_every", "run", "positive", "default 10", "K"),
    RunOption("randomize", "run", "ranges", "draw this plant parameter, obs_noise or action_delay afresh each "
              "training episode (repeatable; LO, HI may end in x: times nominal)", "NAME=LO:HI"),
    RunOption("randomize_from", "run", "text", "start: drawn plants from the first episode (default); success: the "
              "nominal plant until the first behavioural success, then drawn plants (a curriculum; --preset "
              "hardware's)", "WHEN"),
    RunOption("validate_on", "run", "text", "nominal (default): the validation suite on the nominal plant; "
              "randomised: also on 8 fixed plants drawn from the --validate-range ranges, or the --randomize ranges "
              "without them (--rig: from the rig file's intervals)", "WHERE"),
    RunOption("validate_ranges", "run", "ranges", "with --validate-on randomised: draw the validation's plants from "
              "this range, apart from training's (repeatable; as --randomize)", "NAME=LO:HI", "--validate-range"),
    RunOption("warmup", "run", "text", "what acts during the agent's random_steps: uniform (default: uniformly random "
              "actions) or a controller (energy-lqr, lqr, pid) with noise: prior data from a classical controller",
              "WHO"),
    RunOption("track_guard", "run", "switch", "guard the track's ends in training episodes, as a rig's software "
              "limit: full force toward the centre where the cart could no longer stop (the success check runs "
              "without it)"),
    RunOption("policy_guard", "run", "switch", "with --track-guard: the controller is the policy behind the guard, "
              "judged and exported with it (a rig's software limit; for short rails)"),
    RunOption("past_commands", "agent", "count", "the agent also observes its own last K commands (default 0); for a "
              "plant with action_delay, K at least the delay makes the delayed plant Markov", "K"),
    RunOption("config", "base", "text", "any hyperparameter (see a run's config.toml)", "FILE.toml"),
    RunOption("rig", "base", "text", "train for this rig (invpend identify writes the file): its plant is the nominal "
              "one, and --preset hardware draws each identified parameter from its interval", "RIG.toml"),
    *(RunOption(name, "agent", "switch", f"switch the {label} on or off (improved DDPG's change; the other agents' "
                "defaults: see --agent)") for name, label in IMPROVEMENTS.items()),
)
"""Every setting of a new run that ``invpend train`` takes, in the order of its help."""


def run_config(settings: Mapping[str, Any]) -> TrainConfig:
    """The configuration a new run trains with, from its settings by :data:`TRAIN_OPTIONS`' names (None, or absent:
    not given): the agent's defaults, its preset, the configuration file, the rig file, then the rest
    (:func:`~invpend.runs.config_file.resolve`). The place settings (seeds, folder) are not the configuration's."""
    given = {o.name: settings[o.name] for o in TRAIN_OPTIONS if settings.get(o.name) is not None}
    given |= {o.name: tuple(given[o.name]) for o in TRAIN_OPTIONS if o.value == "ranges" and o.name in given}
    layer = {o.name: o.layer for o in TRAIN_OPTIONS}
    top = {name: v for name, v in given.items() if layer[name] == "run"}
    switches = {name: v for name, v in given.items() if layer[name] == "agent"}
    return resolve(agent_of(given.get("agent"), given.get("config")), given.get("preset", "paper"),
                   given.get("config"), switches, rig=given.get("rig"), **top)
