"""The learned model of the plant (:mod:`invpend.agents.model`): it learns the dynamics from the pool, the
reward and termination it gives imagined observations are the task's, imagined rollouts end where they leave
the track, a run with it learns its model inside the compiled episode, and bad settings are refused."""

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents import model as dynamics
from invpend.agents.config import AgentConfig
from invpend.agents.replay import Transitions, replay_init
from invpend.envs.task import TaskConfig, observation, outcome
from invpend.errors import InvalidValue
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.variation import fixed
from invpend.training.config import TrainConfig
from invpend.training.episode import imagined_verdict, init_carry, make_episode_fn

CFG = AgentConfig.for_agent("sac", model_ensemble=3, model_hidden=(64, 64))


@cache
def plant_transitions(n: int = 3000, seed: int = 0):
    """``n`` transitions of the nominal plant from states spread over its range, with uniformly random actions:
    (obs, action, reward, next obs, terminated), numpy."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-3.6, -3.0, -np.pi, -8.0]), np.array([3.6, 3.0, np.pi, 8.0])
    states = rng.uniform(lo, hi, (n, 4))
    actions = rng.uniform(-1.0, 1.0, (n, 1)).astype(np.float32)
    plant = PlantParams()
    rig_params = fixed({}, plant)

    def one(s, f):
        state, _ = rig.reset(None, s, rig_params, rig.Wiring())
        state, _ = rig.advance(state, f, rig_params, rig.Wiring())
        return (state.plant, observation(state.plant), *outcome(state.plant, state.applied, TaskConfig(),
                                                                 plant.track_limit))

    step = jax.jit(jax.vmap(one))
    nxt, obs2, r, term = jax.device_get(step(jnp.asarray(states), jnp.asarray(actions[:, 0] * plant.force_limit)))
    return np.asarray(observation(states)), actions, np.asarray(r, np.float32), np.asarray(obs2), np.asarray(term)


def pool_of(obs, action, reward, next_obs, terminal):
    replay = replay_init(len(reward), obs.shape[1])
    data = Transitions(jnp.asarray(obs), jnp.asarray(action), jnp.asarray(reward), jnp.asarray(next_obs),
                       jnp.asarray(terminal, jnp.float32))
    return replay._replace(data=data, size=jnp.int32(len(reward)))


@pytest.mark.slow
def test_the_model_learns_the_plant_from_the_pool():
    obs, action, reward, next_obs, term = plant_transitions()
    train, held = slice(0, 2500), slice(2500, None)
    replay = pool_of(obs[train], action[train], reward[train], next_obs[train], term[train])
    fit = jax.jit(lambda s, k: dynamics.fit(CFG, s, replay, k))
    state = dynamics.init(CFG, jax.random.PRNGKey(0))
    for k in jax.random.split(jax.random.PRNGKey(1), 1500):
        state, _ = fit(state, k)
    predicted = np.asarray(dynamics.predict(CFG, state, jnp.asarray(obs[held]), jnp.asarray(action[held])))
    change = next_obs[held] - obs[held]
    error = np.sqrt(np.mean((predicted - next_obs[held][None]) ** 2, axis=(0, 1)))
    spread = np.std(change, axis=0)
    # each feature's change predicted on held-out transitions to a small part of its spread
    assert np.all(error < 0.2 * spread), (error, spread)


def test_the_imagined_reward_and_termination_are_the_tasks():
    obs, action, reward, next_obs, term = plant_transitions()
    assert 0 < term.sum() < len(term)  # both kinds are among them
    verdict = imagined_verdict(TrainConfig(agent_config=AgentConfig.for_agent("sac")))
    r, t = verdict(jnp.asarray(next_obs), jnp.asarray(action))
    np.testing.assert_allclose(np.asarray(r), reward, rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(np.asarray(t), term)


@pytest.mark.slow
def test_an_imagined_rollout_keeps_the_transition_that_leaves_the_track():
    cfg = CFG.replace(model_horizon=6)
    state = dynamics.init(cfg, jax.random.PRNGKey(0))
    obs = jnp.asarray(plant_transitions()[0][:64])
    # a track that everything but the starts is off: each rollout's first step leaves it
    leaves = dynamics.imagine(cfg, state, lambda o, k: jnp.zeros((o.shape[0], 1)),
                              lambda o, a: (jnp.zeros(o.shape[0]), jnp.ones(o.shape[0], bool)), obs,
                              jax.random.PRNGKey(1))
    np.testing.assert_array_equal(np.asarray(leaves.obs), np.asarray(obs))
    assert np.all(np.asarray(leaves.terminal) == 1.0)
    # on a track without ends the depths drawn spread over the horizon: some starts are not the pool's
    stays = dynamics.imagine(cfg, state, lambda o, k: jnp.zeros((o.shape[0], 1)),
                             lambda o, a: (jnp.zeros(o.shape[0]), jnp.zeros(o.shape[0], bool)), obs,
                             jax.random.PRNGKey(1))
    moved = np.any(np.asarray(stays.obs) != np.asarray(obs), axis=1)
    assert 0 < moved.sum() < len(moved)
    assert np.all(np.asarray(stays.terminal) == 0.0)


@pytest.mark.slow
def test_a_run_with_a_model_fits_it_inside_the_compiled_episode():
    ac = AgentConfig.for_agent("sac", model_ensemble=2, model_hidden=(32, 32), minibatch=32, learning_starts=32,
                               replay_capacity=400, pool_capacity=400)
    cfg = TrainConfig(seed=0, task=TaskConfig(duration=3), agent_config=ac)
    first = init_carry(cfg)
    carry, stats = jax.jit(make_episode_fn(cfg))(first)
    assert bool(stats.finite) and int(stats.length) > 32
    moved = jax.tree_util.tree_map(lambda a, b: bool(jnp.any(a != b)), first.model.params, carry.model.params)
    assert all(jax.tree_util.tree_leaves(moved))
    # without a model the carry holds none
    assert init_carry(cfg.replace(agent_config=ac.replace(model_ensemble=0))).model == ()


@pytest.mark.parametrize("change", [{"model_ensemble": -1}, {"model_horizon": 0}, {"model_fraction": 1.5},
                                    {"model_lr": 0.0}, {"model_hidden": ()}, {"model_hidden": (64, 0)}])
def test_bad_model_settings_are_refused(change):
    with pytest.raises(InvalidValue):
        AgentConfig.for_agent("sac", **change)
