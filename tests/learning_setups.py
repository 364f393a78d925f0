"""The runs of the learning tests, in one place: the tests train one seed each, and
``bench/learning_budgets.py`` trains many seeds of the same runs, natively and with XLA capped at AVX, to
measure the distribution each budget is derived from.

XLA compiles for the host CPU, so a seed's trajectory differs from machine to machine (in the last digits
at first, then in everything); a budget must hold for the distribution, not for one seed. Each budget below
is 1.5 times the worst episode count measured over the seeds of both runs, rounded up to ten (``MEASURED``).

A randomised agent that does not observe its past commands is not among them: with a delay of up to two
steps its problem is not Markov, and its episodes to the first success have a long tail (AVX, seeds 0-9:
37, 120, 84, 154, 34, 91, 97, 85, more than 197, 32), so no budget of a few minutes holds for every seed.
The report's randomised agent observes its commands; the setup ``randomised-commands`` is that agent with the
track's ends guarded in its training episodes (``track_guard``, as the efficient preset trains), and
``nominal-patience`` is the fast preset's scored run, guarded too. The guard takes a few times fewer episodes to
the first success, and these are the two longest runs of the learning tests, which CI runs twice. The setup
``efficient`` is ``--preset efficient`` itself: the guard and hidden layers of 64 and 64.

TD3 has no learning test of its own: with the fast preset its episodes to the first success have a long tail
(AVX, seeds 0-9: 95, 19, 95, 130, 72, 122, 26, 125, 83, 120), which would make its budget about 200 episodes,
minutes in every CI pass. Its update is improved DDPG's critic and actor steps (tested here through improved
DDPG) with the actor and targets delayed, which ``tests/agents/test_agent_interface.py`` tests; ``invpend reproduce``
measures it over 20 seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

from invpend.agents.config import AgentConfig
from invpend.reproduction.reproduce import RANDOMISATION, RANDOMISED_PAST_COMMANDS
from invpend.training.config import TrainConfig
from invpend.training.presets import apply_preset


@dataclass(frozen=True)
class Setup:
    """One learning test's run."""

    seed: int
    """The seed the test trains."""
    budget: int
    """The test's episode budget: training stops there (``max_episodes``) and the test then fails."""
    patience: int = 0
    """Validations without improvement before a scored run stops (0: stop at the first success)."""
    kept_holds: int = 0
    """How many of the validation suite's episodes the kept policy holds at least (the worst seed measured)."""
    agent: str = "improved-ddpg"
    """The agent trained."""
    track_guard: bool = False
    """Whether the track's ends are guarded in the training episodes (``TrainConfig.track_guard``)."""
    preset: str = "fast"
    """The preset trained (:mod:`invpend.training.presets`)."""
    stop: str = "first-success"
    """The run's stop rule: the first success, which the budgets measured before the suite judged controllers, or
    'controller' (the setups measured to the first controller)."""

    def config(self, seed: int | None = None, max_episodes: int | None = None) -> TrainConfig:
        raise NotImplementedError


def _preset(preset: str, agent: str, seed: int, max_episodes: int, **fields) -> TrainConfig:
    return apply_preset(TrainConfig(agent_config=AgentConfig.for_agent(agent), seed=seed,
                                    max_episodes=max_episodes, checkpoint_every=100, **fields), preset)


@dataclass(frozen=True)
class Nominal(Setup):
    """The agent (improved DDPG unless told), fast preset unless told, on the nominal plant."""

    def config(self, seed=None, max_episodes=None):
        cfg = _preset(self.preset, self.agent, self.seed if seed is None else seed, max_episodes or self.budget,
                      track_guard=self.track_guard)
        return cfg.replace(stop=self.stop, patience=self.patience)


@dataclass(frozen=True)
class Randomised(Setup):
    """Improved DDPG, fast preset, each episode's plant drawn from every range of the robustness grids; with
    ``past_commands`` its last commands observed and the policies validated on drawn plants."""

    past_commands: int = 0

    def config(self, seed=None, max_episodes=None):
        cfg = _preset(self.preset, self.agent, self.seed if seed is None else seed, max_episodes or self.budget,
                      randomize=RANDOMISATION, track_guard=self.track_guard).replace(stop=self.stop)
        if self.past_commands:
            cfg = cfg.replace(validate_on="randomised",
                              agent_config=cfg.agent_config.replace(past_commands=self.past_commands))
        return cfg


MEASURED: dict[str, dict[str, list[int | None]]] = {
    "nominal": {"native": [21, 31, 16, 87, 16, 18, 26, 72, 21, 35],
                "AVX": [24, 30, 29, 33, 103, 27, 17, 51, 18, 73]},
    # guarded; unguarded they were native 67 26 112 32 56 56 33 55 40 29 and AVX 43 102 44 66 55 61 55 56 25 28
    "randomised-commands": {"native": [5, 12, 6, 9, 7, 7, 10, 5, 20, 14],
                            "AVX": [7, 8, 8, 14, 10, 6, 12, 5, 42, 12]},
    # guarded, scored after every successful episode; the kept policy held all 32 of the suite's episodes on 19 of
    # the 20, 27 on native seed 3; on an AMD EPYC with AVX-512 (2026-12-25) it held natively 23 32 32 17 32 15 32 32
    # 32 32 and with AVX 32 32 32 29 32 30 32 26 32 32, stopping at native 6 15 12 10 20 10 17 13 18 17 and AVX 22 14
    # 15 10 13 14 15 10 22 16: the held count of one seed's kept policy is a draw from a wide distribution, whose
    # worst measured is 15 (scored every 5 episodes on the five-episode suite before, they stopped at native
    # 20 30 15 30 45 30 30 20 35 30 and AVX 30 25 40 25 25 25 30 25 45 30); their first successes are the setup
    # guard's, episode for episode
    "nominal-patience": {"native": [15, 13, 12, 13, 14, 18, 19, 16, 15, 14],
                         "AVX": [15, 16, 15, 17, 17, 17, 24, 16, 15, 15]},
    "sac": {"native": [31, 37, 17, 33, 20, 16, 10, 50, 29, 31],
            "AVX": [17, 25, 12, 21, 44, 26, 17, 54, 40, 46]},
    # native: the same runs by bench/efficient_recipe.py (variant improved-ddpg-guard, which scores no policy)
    "guard": {"native": [11, 6, 7, 11, 8, 3, 13, 14, 11, 7],
              "AVX": [5, 8, 6, 5, 12, 11, 11, 7, 10, 9]},
    # to the first controller (the kept policy holds every episode of the validation suite); native: the same runs
    # by bench/episodes_to_controller.py (improved DDPG, preset efficient). To the first success they were native
    # 4 8 8 7 12 12 5 8 11 6 and AVX 15 4 7 10 6 7 5 5 18 13 (bench/efficient_recipe.py)
    "efficient": {"native": [22, 12, 8, 7, 13, 12, 7, 8, 11, 30],
                  "AVX": [15, 13, 8, 16, 16, 18, 6, 21, 26, 13]},
}
"""Episodes to the first behavioural success (``nominal-patience``: episodes until the run stopped; ``efficient``: to
the first controller, where it stops), seeds
0-9, by ``python bench/learning_budgets.py --isa native`` and ``--isa AVX``. "native" is the CPU of the day: an
Intel Xeon with AVX-512 for ``nominal`` and ``sac``, an AMD EPYC with AVX2 for the guarded setups (each run's
``config.toml`` records it)."""

SETUPS: dict[str, Setup] = {
    "nominal": Nominal(seed=0, budget=160),
    "randomised-commands": Randomised(seed=1, budget=70, past_commands=RANDOMISED_PAST_COMMANDS, track_guard=True),
    "nominal-patience": Nominal(seed=0, budget=40, patience=2, kept_holds=12, track_guard=True),
    "sac": Nominal(seed=0, budget=90, agent="sac"),
    "guard": Nominal(seed=0, budget=30, track_guard=True),
    "efficient": Nominal(seed=0, budget=50, preset="efficient", stop="controller"),
}
"""The learning tests' runs by name (``bench/learning_budgets.py --setup NAME``)."""
