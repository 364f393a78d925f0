"""The recursive small experience pool: splitting, scoring, the median rule, settlement and mixing."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.agents.replay import (
    Transitions,
    _ranked_median,
    empty_transitions,
    evaluate_small_pool,
    pools_init,
    pools_settle,
    pools_size,
    replay_add,
    replay_init,
    sample_minibatch,
    split_episode,
)
from invpend.envs.task import OBS_DIM

pytestmark = pytest.mark.usefixtures("float64")


def episode_with_rewards(rewards, steps=20):
    ep = empty_transitions((steps,), OBS_DIM)
    r = jnp.zeros(steps, jnp.float32).at[: len(rewards)].set(jnp.asarray(rewards, jnp.float32))
    return ep._replace(reward=r)


def test_split_into_consecutive_pools():
    ep = episode_with_rewards(np.arange(20.0))
    chunks, lengths = split_episode(ep, jnp.int32(13), 4, 5)
    np.testing.assert_array_equal(lengths, [3, 3, 3, 4])  # floor(i*13/4) boundaries: 0, 3, 6, 9, 13
    np.testing.assert_array_equal(chunks.reward[3, :4], [9, 10, 11, 12])


def test_evaluation_function_is_mean_reward():
    rewards = jnp.array([[1.0, 2.0, 3.0, 99.0], [5.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(evaluate_small_pool(rewards, jnp.array([3, 1])), [2.0, 5.0])
    assert evaluate_small_pool(rewards, jnp.array([0, 1]))[0] == -np.inf


@pytest.mark.slow
def test_median_rule_and_recursive_settlement():
    # capacity for 2 small pools of 5 transitions
    pools = pools_init(10, 5, 100, OBS_DIM)
    # episode 1: pools scoring 1, 2, 3, 4 (median 2.5): the two best are accepted
    ep = episode_with_rewards([1] * 5 + [2] * 5 + [3] * 5 + [4] * 5)
    pools, accepted = pools_settle(pools, ep, jnp.int32(20), 4)
    assert int(accepted) == 2
    assert sorted(np.asarray(pools.score).tolist()) == [3.0, 4.0]
    assert int(pools_size(pools)) == 10
    # episode 2: scores 10, 0, 0, 0; median of all eight scores is 2.5: 10 is accepted, and as the pool
    # is full the lowest-scoring small pool (3, not the oldest) is dropped for it
    ep = episode_with_rewards([10] * 5 + [0] * 15)
    pools, accepted = pools_settle(pools, ep, jnp.int32(20), 4)
    assert int(accepted) == 1
    assert sorted(np.asarray(pools.score).tolist()) == [4.0, 10.0]
    # episode 3: scores 3.5 x 4 (at least the median 3.25... of all 12): accepted by the median rule,
    # but each scores below everything the full pool holds, so the pool keeps what it has
    ep = episode_with_rewards([3.5] * 20)
    pools, accepted = pools_settle(pools, ep, jnp.int32(20), 4)
    assert int(accepted) == 0
    assert sorted(np.asarray(pools.score).tolist()) == [4.0, 10.0]
    assert int(pools.history_count) == 12


def test_the_running_median_is_nanmedian_of_the_history_also_when_the_ring_wraps():
    """The sorted copy of the history gives the same median as sorting the whole history (as the first
    implementation did), bit for bit, through episodes of 1 to 4 valid scores and a ring that wraps."""
    rng = np.random.default_rng(0)
    pools = pools_init(20, 5, 7, OBS_DIM)
    settle = jax.jit(lambda p, ep, n: pools_settle(p, ep, n, 4))
    for _ in range(40):
        length = int(rng.integers(1, 21))
        rewards = np.round(rng.normal(size=20) * 3, 1)  # rounded: ties occur
        pools, _ = settle(pools, episode_with_rewards(rewards), jnp.int32(length))
        seen = np.asarray(pools.history)
        ranked = np.asarray(pools.ranked)
        finite = np.sort(seen[~np.isnan(seen)])
        np.testing.assert_array_equal(ranked[: len(finite)], finite)
        assert np.all(np.isinf(ranked[len(finite):]))
        median = _ranked_median(pools.ranked, jnp.minimum(pools.history_count, 7))
        assert float(median) == float(jnp.nanmedian(pools.history))
    assert int(pools.history_count) > 7  # the ring wrapped


@pytest.mark.slow
def test_minibatch_mixing():
    cfg = AgentConfig.for_agent("improved-ddpg", minibatch=16, pool_fraction=0.25, replay_capacity=100)
    replay = replay_init(100, OBS_DIM)
    for _ in range(50):
        replay = replay_add(replay, Transitions(jnp.zeros(5), jnp.zeros(1), jnp.float32(-1.0), jnp.zeros(5),
                                                jnp.float32(0)))
    pools = pools_init(40, 10, 100, OBS_DIM)
    # Fewer than a minibatch in the effective pool: all from the main pool.
    ep = episode_with_rewards([7.0] * 10, steps=10)
    pools, _ = pools_settle(pools, ep, jnp.int32(10), 1)
    batch = sample_minibatch(cfg, replay, pools, jax.random.PRNGKey(0))
    assert int(jnp.sum(batch.reward == 7.0)) == 0
    # At least a minibatch: exactly round(0.25 * 16) = 4 come from it.
    pools, _ = pools_settle(pools, ep, jnp.int32(10), 1)
    assert int(pools_size(pools)) == 20
    for seed in range(5):
        batch = sample_minibatch(cfg, replay, pools, jax.random.PRNGKey(seed))
        assert int(jnp.sum(batch.reward == 7.0)) == 4 and int(jnp.sum(batch.reward == -1.0)) == 12
    # Without the small pool, never.
    plain = cfg.replace(small_pool=False)
    assert int(jnp.sum(sample_minibatch(plain, replay, pools, jax.random.PRNGKey(0)).reward == 7.0)) == 0


def test_replay_is_a_fifo_ring():
    replay = replay_init(3, OBS_DIM)
    for i in range(5):
        replay = replay_add(replay, Transitions(jnp.zeros(5), jnp.zeros(1), jnp.float32(i), jnp.zeros(5),
                                                jnp.float32(0)))
    assert int(replay.size) == 3 and sorted(np.asarray(replay.data.reward).tolist()) == [2.0, 3.0, 4.0]
