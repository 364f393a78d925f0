"""Critic targets against hand-computed values, the update, and the networks' shapes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents import ddpg
from invpend.agents.actor_critic import q_values
from invpend.agents.config import AgentConfig
from invpend.agents.replay import Transitions
from invpend.rig.params import PlantParams

pytestmark = pytest.mark.usefixtures("float64")

FORCE_LIMIT = PlantParams().force_limit


def constant_critics(state, values):
    """Make every target critic return a constant: zero last-layer kernel, bias = value."""
    def set_critic(params, i, v):
        last = params["params"]["Dense_3"]
        last = {"kernel": last["kernel"].at[i].set(0.0), "bias": last["bias"].at[i].set(v)}
        return {"params": {**params["params"], "Dense_3": last}}

    target = state.critic_target
    for i, v in enumerate(values):
        target = set_critic(target, i, v)
    return state._replace(critic_target=target)


def batch_of(rewards, terminal):
    n = len(rewards)
    return Transitions(jnp.zeros((n, 5)), jnp.zeros((n, 1)), jnp.asarray(rewards, jnp.float32),
                       jnp.ones((n, 5)), jnp.asarray(terminal, jnp.float32))


def test_single_critic_target_by_hand():
    cfg = AgentConfig.for_agent("ddpg")
    state = constant_critics(ddpg.agent_init(cfg, jax.random.PRNGKey(0)), [2.0])
    y = ddpg.critic_target(cfg, ddpg.networks(cfg, FORCE_LIMIT), state, batch_of([1.0, -0.5], [0.0, 1.0]),
                           jax.random.PRNGKey(1))
    # y = r + 0.995 * (1 - terminal) * 2.0
    np.testing.assert_allclose(y, [1.0 + 0.995 * 2.0, -0.5], rtol=1e-6)


def test_twin_target_takes_the_smaller_critic():
    cfg = AgentConfig.for_agent("improved-ddpg", target_smoothing=False)
    state = constant_critics(ddpg.agent_init(cfg, jax.random.PRNGKey(0)), [2.0, -1.0])
    y = ddpg.critic_target(cfg, ddpg.networks(cfg, FORCE_LIMIT), state, batch_of([1.0, 3.0], [0.0, 0.0]),
                           jax.random.PRNGKey(1))
    np.testing.assert_allclose(y, [1.0 - 0.995, 3.0 - 0.995], rtol=1e-6)


def test_target_smoothing_noise_is_clipped():
    """With a huge sigma every noise sample is clipped to +-c, so the target action is known by hand."""
    cfg = AgentConfig.for_agent("improved-ddpg", smoothing_sigma=1e6, smoothing_clip=0.5)
    nets = ddpg.networks(cfg, FORCE_LIMIT)
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    batch = batch_of([0.0] * 64, [0.0] * 64)
    key = jax.random.PRNGKey(7)
    mu = nets.actor.apply(state.actor_target, batch.next_obs)
    signs = jnp.sign(jax.random.normal(key, mu.shape, jnp.float32))
    a_hand = jnp.clip(mu + 0.5 * signs, -1, 1)
    q_hand = jnp.min(q_values(nets.critic, state.critic_target, batch.next_obs, a_hand), axis=0)
    y = ddpg.critic_target(cfg, nets, state, batch, key)
    np.testing.assert_allclose(y, 0.995 * q_hand, rtol=1e-5)
    # and smoothing changes the target relative to no smoothing
    y_plain = ddpg.critic_target(cfg.replace(target_smoothing=False), nets, state, batch, key)
    assert not np.allclose(y, y_plain)


@pytest.mark.slow
def test_update_reduces_critic_loss_on_a_fixed_batch():
    cfg = AgentConfig.for_agent("improved-ddpg", tau=1.0)
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    k = jax.random.PRNGKey(3)
    batch = Transitions(jax.random.normal(k, (128, 5)), jax.random.uniform(k, (128, 1), minval=-1, maxval=1),
                        jax.random.normal(k, (128,)), jax.random.normal(k, (128, 5)), jnp.zeros(128))
    cfg_fixed = cfg.replace(discount=0.0)  # the target is then the reward alone: a regression problem
    step = jax.jit(lambda s, key: ddpg.update(cfg_fixed, ddpg.networks(cfg_fixed, FORCE_LIMIT), s, batch, key))
    losses = []
    for i in range(200):
        state, m = step(state, jax.random.PRNGKey(i))
        losses.append(float(m["critic_loss"]))
    assert losses[-1] < 0.2 * losses[0]
    assert int(state.updates) == 200


@pytest.mark.slow
def test_soft_target_update_moves_by_tau():
    cfg = AgentConfig.for_agent("ddpg", tau=0.1)
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    state = state._replace(actor_target=jax.tree_util.tree_map(jnp.zeros_like, state.actor))
    new, _ = ddpg.update(cfg, ddpg.networks(cfg, FORCE_LIMIT), state, batch_of([0.0] * 8, [0.0] * 8),
                         jax.random.PRNGKey(1))
    for t, a in zip(jax.tree_util.tree_leaves(new.actor_target), jax.tree_util.tree_leaves(new.actor), strict=False):
        np.testing.assert_allclose(t, 0.1 * a, rtol=1e-5, atol=1e-7)


def test_target_update_every_skips_updates():
    cfg = AgentConfig.for_agent("ddpg", target_update_every=2)
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    b = batch_of([1.0] * 8, [0.0] * 8)
    s1, _ = ddpg.update(cfg, ddpg.networks(cfg, FORCE_LIMIT), state, b, jax.random.PRNGKey(1))
    s2, _ = ddpg.update(cfg, ddpg.networks(cfg, FORCE_LIMIT), s1, b, jax.random.PRNGKey(2))
    leaf = lambda s: s.actor_target["params"]["Dense_2"]["kernel"]  # noqa: E731
    np.testing.assert_array_equal(leaf(s1), leaf(state))
    assert not np.array_equal(leaf(s2), leaf(s1))


def test_network_shapes_follow_the_paper():
    cfg = AgentConfig.for_agent("improved-ddpg")
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    a = state.actor["params"]
    assert [a[f"Dense_{i}"]["kernel"].shape for i in range(3)] == [(5, 128), (128, 200), (200, 1)]
    c = state.critic["params"]
    assert c["Dense_0"]["kernel"].shape == (2, 5, 128)  # two critics stacked
    assert c["Dense_1"]["kernel"].shape == (2, 128, 200) and c["Dense_2"]["kernel"].shape == (2, 1, 200)
    assert jax.tree_util.tree_leaves(state.actor)[0].dtype == jnp.float32


@pytest.mark.parametrize("bad", [dict(discount=1.0), dict(tau=0.0), dict(noise="pink"), dict(minibatch=0),
                                 dict(pool_fraction=1.5)])
def test_bad_agent_config(bad):
    with pytest.raises(ValueError):
        AgentConfig.for_agent("ddpg", **bad)
