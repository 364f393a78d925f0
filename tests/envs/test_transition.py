"""The task's one transition (invpend.envs.transition): every loop of the task steps through it, and its float twin
(the Gymnasium environment's) agrees with it."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.envs.float_transition import float_transition
from invpend.envs.gym_env import CartPoleSwingUpEnv
from invpend.envs.task import TaskConfig, observation, outcome
from invpend.envs.transition import TaskState, TaskWiring, observed_outcome, start, transition
from invpend.rig import scalar
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.variation import fixed

EVERY_EFFECT = PlantParams(actuator_lag=0.03, force_deadband=0.4, coulomb_friction=0.5, pivot_friction=0.003,
                           x_resolution=5e-5, theta_counts=2048, track_limit=0.8)
TASK = TaskConfig(x_weight=2.0, force_weight=0.1)


@pytest.mark.twin
@pytest.mark.usefixtures("float64")
@pytest.mark.parametrize(("seed", "guard"), [(0, None), (1, "rig"), (2, EVERY_EFFECT)])
def test_the_float_twin_is_the_transition_with_every_effect_on(seed, guard):
    """Random actions and disturbances over 300 steps of a short rail, with lag, dead zone, dry and hinge friction,
    encoders, a delay of two steps and the guard where there is one: the float twin and the JAX transition give the
    same states, observations, rewards, terminations and applied actions to 1e-10."""
    rng = np.random.default_rng(seed)
    float_params, float_rig_wiring = scalar.float_rig(EVERY_EFFECT, action_delay=2)
    params = fixed({"action_delay": 2}, EVERY_EFFECT)
    float_wiring = TaskWiring(float_rig_wiring, TASK, guard)
    wiring = TaskWiring(rig.Wiring(substeps=EVERY_EFFECT.substeps, delayed=True, estimate=True), TASK, guard)
    step = jax.jit(lambda state, a, d: transition(None, state, a, params, wiring, d))
    begin = np.array([0.3, 0.5, math.pi - 0.2, 0.0])
    a = start(rig.reset(None, begin, float_params, float_rig_wiring, backend=scalar.FLOAT)[0], 0)
    b = start(rig.reset(None, begin, params, wiring.rig)[0], 0)
    limit = float(float_params.constants.force_limit)
    ended = 0
    for _ in range(300):
        action, d = float(np.float32(rng.uniform(-1, 1))), rng.normal(0, 0.5)  # the actions an agent gives
        a, obs_a, r_a, term_a, info_a = float_transition(a, action, float_params, float_wiring, limit, d)
        b, obs_b, r_b, term_b, info_b = step(b, jnp.asarray([action], jnp.float32), d)
        np.testing.assert_allclose(a.rig.plant, np.asarray(b.rig.plant), rtol=0, atol=1e-10)
        np.testing.assert_allclose(obs_a, np.asarray(obs_b), rtol=0, atol=1e-6)  # both float32
        assert abs(r_a - float(r_b)) < 1e-10 and term_a == bool(term_b)
        assert info_a["action"] == pytest.approx(float(info_b["action"][0]), abs=1e-7)
        ended += term_a
    # the rail is short: without the guard the cart leaves it (the termination is compared where it is true)
    assert (ended > 0) if guard is None else (ended == 0)


@pytest.mark.usefixtures("float64")
def test_the_transition_remembers_the_agents_commands_and_shows_them():
    params = fixed({}, PlantParams())
    wiring = TaskWiring(rig.Wiring())
    state = start(rig.reset(None, np.array([0.0, 0.0, math.pi, 0.0]), params, wiring.rig)[0], 3)
    for action in (0.5, -0.25):
        state, obs, *_ = transition(None, state, jnp.asarray([action], jnp.float32), params, wiring)
    np.testing.assert_array_equal(np.asarray(state.commands), [-0.25, 0.5, 0.0])
    np.testing.assert_array_equal(np.asarray(obs[5:]), [-0.25, 0.5, 0.0])
    np.testing.assert_array_equal(np.asarray(obs[:5]), np.asarray(observation(state.rig.plant)))


@pytest.mark.usefixtures("float64")
def test_the_imagined_verdict_is_the_tasks_on_the_state_the_observation_shows():
    state = np.array([0.4, -0.2, 2.5, 1.0])
    obs = np.asarray(observation(state), np.float64)
    r, term = observed_outcome(jnp.asarray(obs), jnp.asarray([0.3]), 15.0, 3.5, TASK)
    r0, term0 = outcome(state, 0.3 * 15.0, TASK, 3.5)
    assert float(r) == pytest.approx(float(r0), abs=1e-6) and bool(term) == bool(term0)


def test_the_gymnasium_environment_steps_the_float_twin():
    """The environment's reward and observation are the twin's from the same state and action."""
    env = CartPoleSwingUpEnv(params=EVERY_EFFECT, task=TASK)
    env.reset(seed=3)
    before = TaskState(env._task.rig, env._task.commands)
    obs, reward, *_ = env.step(np.array([0.7], np.float32))
    action = float(np.float32(0.7))  # as the environment reads it
    _, obs_twin, r_twin, _, _ = float_transition(before, action, env._rig_params, env._wiring, env._force_limit)
    np.testing.assert_array_equal(obs, obs_twin)
    assert reward == r_twin
