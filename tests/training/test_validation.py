"""Keeping the best policy: the validation suite, its score, patience, and the policies a scored run keeps."""

import math

import jax
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.controllers.policy import load_policy
from invpend.controllers.registry import make_controller
from invpend.envs.task import TaskConfig, wrap_angle
from invpend.errors import InvalidValue
from invpend.evaluation.simulate import simulate
from invpend.rig.disturbances import PAPER_NOISE_SEED, Recorded
from invpend.rig.params import PlantParams
from invpend.runs.config_file import from_dict, resolve
from invpend.runs.progress import read_progress
from invpend.runs.runner import train
from invpend.runs.stopping import patience_spent, rank
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry
from invpend.training.validation import (
    DRAWN_PLANTS,
    EPISODES,
    STARTS,
    drawn_plants,
    is_controller,
    make_validation,
    score,
    suite,
    suite_loops,
    track_limits,
)

pytestmark = pytest.mark.usefixtures("float64")

SMALL = TrainConfig(agent_config=AgentConfig.for_agent(
    "improved-ddpg", replay_capacity=20000, pool_capacity=2000), task=TaskConfig(duration=4))


def test_the_suite_spans_the_task_and_shares_no_seed_with_the_experiments():
    episodes = suite(PlantParams(), 1250)
    assert len(episodes.names) == EPISODES == 32 and episodes.forces.shape == (32, 1250)
    kinds = [name.split(", ")[0] for name in episodes.names]
    assert {kind: kinds.count(kind) for kind in STARTS} == STARTS
    x, v, theta, omega = episodes.starts.T
    hanging, anywhere, upright = (np.array([k == kind for k in kinds]) for kind in STARTS)
    assert np.all(np.abs(x) <= 0.35) and np.ptp(x) > 0.3  # within a tenth of the 3.5 m rail, and spread
    assert np.all(np.abs(wrap_angle(theta[hanging] - math.pi)) <= 0.5) and np.ptp(omega[hanging]) > 1.0
    assert np.all(np.abs(theta[upright]) <= 0.15) and np.all(v[anywhere] == 0) and np.all(omega[anywhere] == 0)
    assert np.ptp(theta[anywhere]) > 3.0
    noise = [int(n.rsplit(" ", 1)[1]) for n in episodes.names if "white noise" in n]
    assert noise == list(range(1, 9)) and PAPER_NOISE_SEED not in noise
    pushed = [f for n, f in zip(episodes.names, episodes.forces, strict=True) if n.endswith("pushes")]
    assert len(pushed) == 8
    for f in pushed:  # two pushes of 2 to 4 N, 0.1 s each, after the swing-up's 5 s
        on = np.nonzero(f)[0]
        assert len(on) == 10 and on[0] * 0.02 >= 6.0 - 1e-9 and np.all((np.abs(f[on]) >= 2) & (np.abs(f[on]) <= 4))
    # the same episodes at every call: a seed of its own
    np.testing.assert_array_equal(suite(PlantParams(), 1250).forces, episodes.forces)


def test_a_short_rigs_suite_starts_inside_its_rail_and_pushes_in_proportion_to_its_force():
    rig = PlantParams(track_limit=0.2, force_limit=4.5, control_period=0.01)
    short, default = suite(rig, 2500), suite(PlantParams(), 1250)
    assert np.all(np.abs(short.starts[:, 0]) <= 0.02)
    np.testing.assert_allclose(short.starts[:, 2:], default.starts[:, 2:])
    np.testing.assert_allclose(short.forces[:, ::2], default.forces * 4.5 / 15.0)  # the same times at 10 ms


def test_a_controller_holds_a_share_of_the_suite():
    assert is_controller(32, 32, 1.0) and not is_controller(31, 32, 1.0)
    assert is_controller(29, 32, 0.9) and not is_controller(28, 32, 0.9)
    with pytest.raises(InvalidValue, match="controller_share"):
        TrainConfig(controller_share=0)
    with pytest.raises(InvalidValue, match="controller_share"):
        TrainConfig(controller_share=1.5)


def test_energy_lqr_is_a_controller_by_the_suite():
    """The classical swing-up holds every start and push: the suite asks what a controller can do."""
    c = make_controller("energy-lqr", PlantParams())
    states = np.asarray(jax.jit(lambda: suite_loops(c.law(), c.initial_memory(), PlantParams(), 1250))())
    assert score(states, 3.5)[1] == EPISODES


def test_the_suite_runs_batched_like_the_step_by_step_simulation(tmp_path):
    from invpend.controllers.policy import save_policy

    cfg = SMALL.replace(seed=4)
    actor = init_carry(cfg).agent.actor
    states = np.asarray(jax.jit(make_validation(cfg))(actor))
    assert states.shape == (EPISODES, 201, 4)
    save_policy(tmp_path, cfg.agent, 15.0, jax.device_get(actor))
    policy = load_policy(tmp_path)
    episodes = suite(PlantParams(), 200)
    for i in range(0, EPISODES, 5):
        ref = simulate(policy, PlantParams(), Recorded(episodes.forces[i]), episodes.starts[i], duration=4.0).states
        np.testing.assert_allclose(states[i], ref, atol=1e-4)


RANGES = ("pole_mass=0.5x:2x", "cart_friction=0:6x", "obs_noise=0:0.02", "action_delay=0:2", "track_limit=2:3.5")


def test_a_randomised_run_also_validates_on_fixed_drawn_plants():
    nominal = SMALL.replace(seed=4, randomize=RANGES)
    cfg = nominal.replace(validate_on="randomised")
    actor = init_carry(cfg).agent.actor
    states = np.asarray(jax.jit(make_validation(cfg))(actor))
    n = EPISODES * (1 + DRAWN_PLANTS)
    assert states.shape == (n, 201, 4) and track_limits(cfg).shape == (n,)
    # the nominal plant's episodes come first, as the nominal suite computes them
    np.testing.assert_array_equal(states[:EPISODES], np.asarray(jax.jit(make_validation(nominal))(actor)))
    # the drawn plants: within the ranges, varied, the same at every call; their tracks are the drawn ones
    plants = drawn_plants(cfg)
    mass, delay = np.asarray(plants.constants.pole_mass), np.asarray(plants.delay)
    assert 0.1 <= mass.min() and mass.max() <= 0.4 and np.ptp(mass) > 0.1 and len(set(delay)) > 1
    np.testing.assert_array_equal(mass, np.asarray(drawn_plants(cfg).constants.pole_mass))
    np.testing.assert_array_equal(track_limits(cfg)[EPISODES:], np.repeat(np.asarray(plants.track_limit), EPISODES))
    # each drawn plant is simulated: its episodes differ from the nominal ones
    assert not np.allclose(states[EPISODES:2 * EPISODES], states[:EPISODES])


def test_validating_on_drawn_plants_needs_ranges():
    from invpend.errors import InvalidValue

    with pytest.raises(InvalidValue, match="randomize"):
        SMALL.replace(validate_on="randomised")
    with pytest.raises(InvalidValue, match="validate_on"):
        SMALL.replace(validate_on="everywhere", randomize=RANGES)


def _run(theta_after, off_track=False):
    """25 s from hanging that is upright from 1 s on with |theta| = theta_after after 5 s."""
    t = np.arange(1251) * 0.02
    theta = np.where(t < 1.0, math.pi, np.where(t < 5.0, 0.1, theta_after))
    states = np.zeros((1251, 4))
    states[:, 2] = theta
    if off_track:
        states[600:, 0] = 4.0
    return states


def test_holding_all_of_the_suite_outscores_any_that_does_not():
    steady = np.stack([_run(0.01)] * 5)
    shaky = np.stack([_run(0.15)] * 5)
    one_lost = np.stack([_run(0.001)] * 4 + [_run(0.001, off_track=True)])
    s_steady, s_shaky, s_lost = (score(s, 3.5) for s in (steady, shaky, one_lost))
    assert s_steady == (pytest.approx(-0.01), 5) and s_shaky == (pytest.approx(-0.15), 5)
    assert s_lost[1] == 4 and s_lost[0] == pytest.approx(-(4 * 0.001 + math.pi) / 5)
    assert s_steady[0] > s_shaky[0] > s_lost[0]
    # with many episodes a lost one costs less than unsteady holding: the rank counts the episodes held first
    many_lost = np.stack([_run(0.001)] * 31 + [_run(0.001, off_track=True)])
    many_shaky = np.stack([_run(0.15)] * 32)
    (lost_score, lost_held), (shaky_score, shaky_held) = score(many_lost, 3.5), score(many_shaky, 3.5)
    assert lost_score > shaky_score
    assert rank({"eval_score": shaky_score, "eval_held": shaky_held}) > rank({"eval_score": lost_score,
                                                                               "eval_held": lost_held})


def _rows(*marks):
    """Progress rows from (success, eval_score or None) pairs, all holding the same episodes."""
    return [{"success": success, "eval_score": score, "eval_held": 5} for success, score in marks]


def test_patience_counts_evaluations_after_the_first_success():
    rows = _rows((False, -3.0), (False, None), (True, -0.5), (True, None), (True, -0.6), (True, -0.4),
                 (True, -0.45), (False, -3.0))
    assert not patience_spent(rows[:5], 2)  # one evaluation without improvement since the first success
    assert not patience_spent(rows[:6], 2)  # -0.4 improved: the count starts again
    assert not patience_spent(rows[:7], 2)
    assert patience_spent(rows[:8], 2)
    assert patience_spent(rows[:5], 1)
    assert not patience_spent(_rows((False, -3.0), (False, -2.0)), 1)  # no success yet


@pytest.mark.slow
def test_a_scored_run_keeps_its_best_last_and_first_success_policies_across_a_resume(tmp_path):
    cfg = SMALL.replace(seed=1, max_episodes=6, stop="none", eval_every=2, checkpoint_every=2)
    straight = train(cfg, tmp_path / "straight")
    rows = read_progress(tmp_path / "straight/progress.csv")
    scored = [r for r in rows if r["eval_score"] is not None]
    assert [r["episode"] for r in scored] == [2, 4, 6]
    assert straight.stopped_by == "max_episodes"
    best_score, best_held = score(_suite_states(load_policy(tmp_path / "straight"), cfg), 3.5)
    assert (best_held, pytest.approx(best_score, abs=1e-4)) == max(map(rank, scored))
    last_score, _ = score(_suite_states(load_policy(tmp_path / "straight", "last-policy"), cfg), 3.5)
    assert last_score == pytest.approx(scored[-1]["eval_score"], abs=1e-4)
    if all(r["eval_score"] <= scored[0]["eval_score"] for r in scored):  # a tie is no improvement: the 2nd is kept
        best, last = load_policy(tmp_path / "straight"), load_policy(tmp_path / "straight", "last-policy")
        assert not np.array_equal(best.weights[0][0], last.weights[0][0])
    assert not (tmp_path / "straight/first-success-policy.npz").exists()  # no success in 6 short episodes

    class Stop(Exception):
        pass

    def stop_after_3(row):
        if row["episode"] == 3:
            raise Stop

    with pytest.raises(Stop):
        train(cfg, tmp_path / "resumed", callback=stop_after_3)  # the checkpoint holds 2 episodes
    train(cfg, tmp_path / "resumed", resume=True)
    for name in ("policy", "last-policy"):
        a, b = load_policy(tmp_path / "straight", name), load_policy(tmp_path / "resumed", name)
        for (wa, ba), (wb, bb) in zip(a.weights, b.weights, strict=True):
            np.testing.assert_array_equal(wa, wb)
            np.testing.assert_array_equal(ba, bb)


def _suite_states(policy, cfg):
    """The suite run by a saved policy through the robustness module's closed loop (an independent path)."""
    from invpend.evaluation.robustness import batched_closed_loop

    episodes = suite(cfg.plant, cfg.episode_steps)
    return np.stack([batched_closed_loop(policy, [{}], f, s)[0] for s, f in zip(episodes.starts, episodes.forces,
                                                                                 strict=True)])


@pytest.mark.slow
@pytest.mark.learning
def test_the_kept_policy_is_the_best_on_the_suite(patient_guarded_run):
    """Fast preset with the track's ends guarded in training, trained on with patience after the first success
    (the setup ``nominal-patience``; the suite runs unguarded): the run stops within its budget, the policy it
    keeps is the best-scored one and holds the suite (see ``learning_setups.py`` for the budget and the held
    count over seeds), and the kept files score as their rows say."""
    from learning_setups import SETUPS

    setup = SETUPS["nominal-patience"]
    result, cfg = patient_guarded_run
    rows = result.rows
    first = next(r for r in rows if r["success"])
    best = max((r for r in rows if r["eval_score"] is not None), key=rank)
    assert result.stopped_by == "success" and first["eval_score"] is not None
    assert best["eval_held"] >= setup.kept_holds and rank(best) >= rank(first)
    # re-scored by the suite's numpy rollouts rather than the training's compiled ones: 32 episodes of 25 s amplify
    # the last bits, and another CPU's rounding (XLA_FLAGS=--xla_cpu_max_isa=SSE4_2) moved a score by 1.4e-4; a
    # relative 1e-3 holds that, and the kept file must still score nearer its own row than any other row's policy
    scores = [r["eval_score"] for r in rows if r["eval_score"] is not None]
    for name, row in (("policy", best), ("first-success-policy", first)):
        kept, _ = score(_suite_states(load_policy(result.out, name), cfg), 3.5)
        assert kept == pytest.approx(row["eval_score"], rel=1e-3)
        assert min(scores, key=lambda s: abs(s - kept)) == row["eval_score"]


def test_a_progress_file_from_before_the_evaluation_columns_still_reads(tmp_path):
    from invpend.runs.progress import PROGRESS

    old = list(PROGRESS)[:list(PROGRESS).index("eval_score")]  # the columns of a file written before them
    values = {"episode": "1", "steps": "30", "updates": "30", "reward": "-190.5", "avg_reward": "-190.5", "q0": "-3.0",
              "paper_criterion": "1", "success": "0", "wall_s": "0.5", "mean_reward": "-190.5",
              "paper_criterion_cumulative": "1", "true_q0": "", "q0_hanging": ""}
    (tmp_path / "progress.csv").write_text(",".join(old) + "\n" + ",".join(values[c] for c in old) + "\n")
    (row,) = read_progress(tmp_path / "progress.csv")
    assert row["eval_score"] is None and row["eval_held"] is None and row["reward"] == -190.5
    assert row["critic_loss"] is None and row["length"] is None


def _judged(*marks):
    """Progress rows from (success, held or None) pairs, scored where held is given (32 episodes)."""
    return [{"success": success, "eval_held": held, "eval_score": None if held is None else -0.1,
             "controller": None if held is None else held == EPISODES, "paper_criterion": False,
             "paper_criterion_cumulative": False} for success, held in marks]


def test_a_run_stops_at_its_first_controller_not_its_first_success():
    from invpend.runs.stopping import RunStatus, StopRule

    rows = _judged((False, None), (True, 5), (False, None), (True, 31), (True, 32))
    rule = StopRule(TrainConfig())
    assert TrainConfig().stop == "controller"
    assert [rule(rows[:k]) for k in range(1, 6)] == [None] * 4 + [RunStatus.CONTROLLER]
    first = StopRule(TrainConfig(stop="first-success"))
    assert first(rows[:2]) == RunStatus.SUCCESS and first(rows[:1]) is None
    # the name files written before the rule was renamed give it, read at the doors (a file, the command line)
    assert from_dict({"stop": "success"}).stop == "first-success" == resolve("ddpg", stop="success").stop
    with pytest.raises(InvalidValue, match="unknown stop rule 'success'"):
        TrainConfig(stop="success")
    # patience counts the evaluations after the first controller
    patient = StopRule(TrainConfig(eval_every=5, patience=1))
    assert patient(rows) is None and patient(rows + _judged((True, 32))) == RunStatus.CONTROLLER
    with pytest.raises(InvalidValue, match="patience"):
        TrainConfig(stop="paper", eval_every=5, patience=1)


def test_an_old_run_folder_stopped_at_success_resumes_with_its_own_rule():
    from invpend.runs.config_file import same_config, to_toml

    old = to_toml(TrainConfig(stop="first-success")).replace('stop = "first-success"', 'stop = "success"')
    assert 'stop = "success"' in old and same_config(old, to_toml(TrainConfig(stop="first-success")))
    assert not same_config(old, to_toml(TrainConfig()))
