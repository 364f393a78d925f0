"""The functional JAX environment (gymnax's interface, the 'functional' extra): the Gymnasium environment's
task step for step, a batch of plants in one vmap, gymnax's autoreset, and the caller's precision."""

import numpy as np
import pytest

pytest.importorskip("gymnax")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from gymnax.environments.environment import Environment  # noqa: E402

from invpend.envs.gym_env import CartPoleSwingUpEnv  # noqa: E402
from invpend.envs.gymnax_env import CartPoleSwingUp  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402
from invpend.rig.step import stack  # noqa: E402
from invpend.rig.variation import fixed  # noqa: E402


def _rollout(env, params, actions):
    key = jax.random.PRNGKey(0)
    def body(state, inputs):
        k, a = inputs
        obs, state, reward, terminated, truncated, info = env.step(k, state, a, params)
        return state, (obs, reward, terminated, truncated, info["final_observation"])

    obs0, state = env.reset(key, params)
    return jax.lax.scan(body, state, (jax.random.split(key, len(actions)), actions))[1]


def test_it_is_a_gymnax_environment_with_its_spaces():
    env = CartPoleSwingUp()
    assert isinstance(env, Environment)
    assert env.action_space().shape == (1,) and env.observation_space(env.default_params).shape == (5,)
    obs, state = env.reset(jax.random.PRNGKey(0), env.default_params)
    assert obs.shape == (5,) and float(obs[1]) == pytest.approx(-1.0)  # hanging: cos(theta) = -1


def test_steps_as_the_gymnasium_environment():
    """Under jax.enable_x64, 150 random actions from hanging: the observations and rewards of the Gymnasium
    environment (numba's plant there, JAX's here)."""
    actions = np.random.default_rng(0).uniform(-1, 1, (150, 1)).astype(np.float32)
    with jax.enable_x64(True):
        env = CartPoleSwingUp()
        _, rewards, terminated, _, final = jax.jit(_rollout, static_argnums=0)(env, env.default_params, actions)
    gym_env = CartPoleSwingUpEnv()
    gym_env.reset(seed=0)
    for t, a in enumerate(actions):
        o, r, term, _, _ = gym_env.step(a)
        np.testing.assert_allclose(final[t], o, atol=1e-6)
        assert abs(float(rewards[t]) - r) < 1e-8 and bool(terminated[t]) == term
        if term:
            break
    assert t >= 50


@pytest.mark.slow
def test_a_batch_of_plants_in_one_vmap():
    env = CartPoleSwingUp()
    masses = (0.1, 0.2, 0.4)
    params = env.default_params.replace(rig=stack([fixed({}, PlantParams(pole_mass=m)) for m in masses]),
                                        max_steps_in_episode=jnp.full(3, 1250))
    push = jnp.ones((40, 1))
    obs, rewards, _, _, _ = jax.jit(jax.vmap(lambda p: _rollout(env, p, push)))(params)
    assert obs.shape == (3, 40, 5)
    assert len({round(float(theta_dot), 4) for theta_dot in obs[:, -1, 2]}) == 3  # each pole swings its own way
    obs_one, _, _, _, _ = _rollout(env, env.default_params.replace(rig=fixed({}, PlantParams(pole_mass=0.4))), push)
    np.testing.assert_allclose(obs[2], obs_one, atol=1e-5)


def test_an_ended_episode_restarts_and_keeps_its_last_observation():
    env = CartPoleSwingUp()
    params = env.default_params.replace(max_steps_in_episode=10)
    obs, _, _, truncated, final = _rollout(env, params, jnp.ones((12, 1)))
    assert bool(truncated[9]) and not bool(truncated[8])
    assert float(obs[9][1]) == pytest.approx(-1.0)  # hanging again
    assert float(final[9][1]) != pytest.approx(-1.0)  # where the pushed pole was


def test_it_computes_in_the_callers_precision():
    env = CartPoleSwingUp()
    obs, state = env.reset(jax.random.PRNGKey(0), env.default_params)
    assert state.rig.plant.dtype == jnp.float32
    with jax.enable_x64(True):
        _, state = env.reset(jax.random.PRNGKey(0), env.default_params)
        assert state.rig.plant.dtype == jnp.float64


@pytest.mark.slow
def test_domain_randomisation_draws_the_gymnax_environments_rigs():
    """Rigs drawn from ranges as a randomised training episode draws them (mass, sensor noise, delay), vmapped:
    each copy's command acts after its own delay, and its observation carries its own noise."""
    from invpend.rig.variation import draw, parse_range

    with jax.enable_x64(True):
        env = CartPoleSwingUp()
        ranges = tuple(parse_range(r) for r in ("pole_mass=0.5x:2x", "obs_noise=0.001:0.01", "action_delay=0:2"))
        keys = jax.random.split(jax.random.PRNGKey(0), 16)
        params = jax.vmap(lambda k: env.default_params.replace(rig=draw(ranges, k)))(keys)
        _, state = jax.vmap(env.reset)(keys, params)
        push = jnp.ones((16, 1))
        forces = []
        for i in range(3):
            obs, state, _, _, _, info = jax.vmap(env.step)(jax.random.split(keys[i], 16), state, push, params)
            forces.append(np.asarray(info["force"]))
        delay = np.asarray(params.rig.delay)
    assert set(delay) == {0, 1, 2}
    for k in range(3):
        np.testing.assert_array_equal(forces[k] > 0, delay <= k)
    true_cos = np.cos(np.asarray(state.rig.plant[:, 2]))
    assert np.all(np.abs(np.asarray(obs[:, 1]) - true_cos) > 0)  # every copy's reading is noisy


def test_a_bad_action_or_params_is_refused_when_traced_and_a_nan_action_is_harmless():
    from invpend.errors import InvalidValue

    env = CartPoleSwingUp()
    params = env.default_params
    key = jax.random.PRNGKey(0)
    _, state = env.reset(key, params)
    with pytest.raises(InvalidValue, match="one value"):
        jax.jit(env.step)(key, state, jnp.zeros(2), params)
    with pytest.raises(InvalidValue, match="EnvParams"):
        env.step(key, state, jnp.zeros(1), {"rig": params.rig})
    obs, after, reward, *_ = jax.jit(env.step)(key, state, jnp.array([jnp.nan]), params)
    still, *_ = jax.jit(env.step)(key, state, jnp.zeros(1), params)
    assert bool(jnp.all(jnp.isfinite(obs))) and bool(jnp.isfinite(reward))
    np.testing.assert_array_equal(np.asarray(obs), np.asarray(still))  # NaN commands what 0 commands
