"""A JAX RL library trains on the environment in the same process (needs the 'compare' extra): SBX's CrossQ
failed with "cond branches must have equal output types" while invpend switched JAX to 64 bits globally."""

import numpy as np
import pytest

sbx = pytest.importorskip("sbx")

pytestmark = [pytest.mark.compare, pytest.mark.slow]


@pytest.mark.parametrize("algo", ["SAC", "CrossQ"])
def test_sbx_trains_on_the_environment_in_the_same_process(algo):
    import gymnasium as gym
    import jax
    import jax.numpy as jnp

    import invpend
    from invpend.controllers.registry import make_controller
    from invpend.evaluation.simulate import simulate

    simulate(make_controller("energy-lqr"), duration=0.5)  # invpend used first, in the same process
    env = gym.make(invpend.ENV_ID, max_episode_steps=100)
    model = getattr(sbx, algo)("MlpPolicy", env, seed=0, learning_starts=100, verbose=0,
                               policy_kwargs={"net_arch": [32, 32]})
    before = jax.tree_util.tree_leaves(model.policy.actor_state.params)
    model.learn(total_timesteps=250)
    after = jax.tree_util.tree_leaves(model.policy.actor_state.params)
    assert any(not np.array_equal(a, b) for a, b in zip(before, after, strict=True)), "the actor learned nothing"
    assert all(leaf.dtype == jnp.float32 for leaf in after)
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert action.shape == (1,) and np.all(np.abs(action) <= 1)
    assert jnp.zeros(1).dtype == jnp.float32
