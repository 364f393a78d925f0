"""The agent learns: improved DDPG with the fast preset swings the pole up from hanging and balances it
(behavioural success, :func:`invpend.envs.task.behavioural_success`, a deterministic 25 s episode) within the
budget of the setup ``nominal`` (``learning_setups.py``, where it is derived from seeds measured on two
instruction sets); the untrained actor never does.
"""

import jax
import numpy as np
import pytest
from learning_setups import SETUPS

from invpend.training.episode import episode_success, init_carry, make_policy_rollout

pytestmark = [pytest.mark.slow, pytest.mark.learning, pytest.mark.usefixtures("float64")]


def test_improved_ddpg_learns_swing_up_and_balance(trained_run):
    result, cfg = trained_run
    untrained = init_carry(cfg).agent.actor
    states, _, _ = jax.jit(make_policy_rollout(cfg))(untrained)
    assert not bool(episode_success(states, cfg))

    assert result.stopped_by == "success", f"no behavioural success in {len(result.rows)} episodes"
    assert result.first_success <= SETUPS["nominal"].budget

    # The exported policy, run outside JAX on the plant, swings up and balances too.
    from invpend.controllers.policy import load_policy
    from invpend.evaluation.metrics import metrics
    from invpend.evaluation.simulate import simulate

    m = metrics(simulate(load_policy(result.out), duration=25.0))
    assert m["balanced"] and m["swing_up_time"] <= 5.0 and not m["left_track"]
    assert np.isfinite(m["rms_force"])


def test_each_budget_is_derived_from_its_measured_seeds():
    """The budgets are 1.5 times the worst of at least 10 seeds on each of two instruction sets, rounded up."""
    from learning_setups import MEASURED

    assert set(MEASURED) == set(SETUPS)
    for name, runs in MEASURED.items():
        assert set(runs) == {"native", "AVX"} and all(len(seeds) >= 10 and None not in seeds for seeds in runs.values())
        worst = max(max(seeds) for seeds in runs.values())
        assert SETUPS[name].budget == -(-int(1.5 * worst) // 10) * 10, name


def test_sac_learns_swing_up_and_balance(tmp_path):
    """SAC, fast preset, seed 0 of the setup ``sac``: its deterministic policy (the squashed mean) swings up and
    balances within the budget derived from its seeds, and so does the policy file it writes."""
    from invpend.controllers.policy import load_policy
    from invpend.evaluation.metrics import metrics
    from invpend.evaluation.simulate import simulate
    from invpend.runs.runner import train

    setup = SETUPS["sac"]
    result = train(setup.config(), tmp_path / "sac")
    assert result.stopped_by == "success", f"no behavioural success in {len(result.rows)} episodes"
    assert result.first_success <= setup.budget
    m = metrics(simulate(load_policy(result.out), duration=25.0))
    assert m["balanced"] and m["swing_up_time"] <= 5.0 and not m["left_track"]


def test_with_the_track_guarded_it_learns_in_a_few_episodes(patient_guarded_run):
    """Improved DDPG, fast preset with the track's ends guarded in the training episodes, seed 0 of the setup
    ``guard``: behavioural success within its budget, a fraction of the unguarded setup's (``nominal``); the
    training episodes run to their end; and its policy file swings up and balances without the guard. The run is
    the setup ``nominal-patience``'s, which is ``guard``'s but for its patience after the first success."""
    import dataclasses

    from invpend.controllers.policy import load_policy
    from invpend.evaluation.metrics import metrics
    from invpend.evaluation.simulate import simulate

    setup = SETUPS["guard"]
    result, cfg = patient_guarded_run
    assert cfg == dataclasses.replace(setup.config(), patience=cfg.patience, max_episodes=cfg.max_episodes)
    assert result.stopped_by == "success", f"no behavioural success in {len(result.rows)} episodes"
    assert result.first_success <= setup.budget < SETUPS["nominal"].budget / 2
    # the random warm-up's episode, which without the guard leaves the track within a few hundred steps, runs to
    # its end, and so do (all but at most one of) the learner's
    lengths = np.diff([0] + [row["steps"] for row in result.rows[:result.first_success]])
    assert lengths[0] == cfg.episode_steps and np.sum(lengths < cfg.episode_steps) <= 1, lengths
    m = metrics(simulate(load_policy(result.out), duration=25.0))
    assert m["balanced"] and m["swing_up_time"] <= 5.0 and not m["left_track"]


def test_the_efficient_preset_learns_a_controller_in_a_few_episodes(efficient_run):
    """Improved DDPG with ``--preset efficient`` (the fast preset, the track's ends guarded in the training
    episodes, hidden layers of 64 and 64), seed 0 of the setup ``efficient``, stopped at the first controller: within
    its budget (derived from 10 seeds on two instruction sets), and its policy file, 64 and 64 wide, run by the
    step-by-step simulation without the guard, holds every start and push of the validation suite, none of which it
    trained on."""
    import numpy as np

    from invpend.controllers.policy import load_policy
    from invpend.evaluation.metrics import held_metrics
    from invpend.evaluation.simulate import simulate
    from invpend.rig.disturbances import Recorded
    from invpend.rig.params import PlantParams
    from invpend.training.validation import EPISODES, suite

    setup = SETUPS["efficient"]
    result = efficient_run
    assert result.stopped_by == "controller", f"no controller in {len(result.rows)} episodes"
    assert result.first_controller <= setup.budget
    policy = load_policy(result.out)
    assert [w.shape[1] for w, _ in policy.weights] == [64, 64, 1]
    episodes = suite(PlantParams(), 1250)
    states = np.stack([simulate(policy, PlantParams(), Recorded(f), s, duration=25.0).states
                       for s, f in zip(episodes.starts, episodes.forces, strict=True)])
    assert held_metrics(states, np.full(EPISODES, 3.5))["held"].all()
