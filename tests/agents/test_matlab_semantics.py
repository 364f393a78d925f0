"""The faithful preset's MATLAB semantics: per-parameter gradient threshold, L2 on weights only, Glorot
initialisation, a bias-free action path, and the critic seeing the force in newtons."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from invpend.agents import ddpg
from invpend.agents.actor_critic import clip_per_parameter, optimiser
from invpend.agents.config import AgentConfig
from invpend.agents.networks import Critic
from invpend.rig.params import PlantParams
from invpend.training.config import TrainConfig
from invpend.training.presets import apply_preset

FORCE_LIMIT = PlantParams().force_limit


def test_per_parameter_clip_scales_each_leaf_on_its_own():
    grads = {"big": jnp.full((4,), 5.0), "small": jnp.array([0.3, 0.4])}  # norms 10 and 0.5
    out, _ = clip_per_parameter(1.0).update(grads, optax.EmptyState())
    assert float(jnp.linalg.norm(out["big"])) == pytest.approx(1.0)
    np.testing.assert_allclose(out["big"], np.full(4, 0.5))
    np.testing.assert_allclose(out["small"], grads["small"])  # below the threshold: untouched


def test_per_parameter_clip_treats_each_twin_critic_alone():
    g = jnp.stack([jnp.full((3, 3), 1.0), jnp.full((3, 3), 0.01)])  # critic 0 norm 3, critic 1 norm 0.03
    out, _ = clip_per_parameter(1.0, stacked=True).update(g, optax.EmptyState())
    assert float(jnp.linalg.norm(out[0])) == pytest.approx(1.0)
    np.testing.assert_allclose(out[1], g[1])
    global_clip, _ = optax.clip_by_global_norm(1.0).update(g, optax.EmptyState())
    assert float(jnp.linalg.norm(global_clip[1])) < 0.011  # the global clip would have shrunk it too


@pytest.mark.slow
def test_l2_regularisation_reaches_weights_not_biases():
    cfg = AgentConfig.for_agent("ddpg", l2_regularisation=1e-2, grad_clip_method="none")
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    opt_actor = optimiser(cfg, cfg.actor_lr)
    params = jax.tree_util.tree_map(lambda p: p + 1.0, state.actor)  # biases non-zero too
    zero = jax.tree_util.tree_map(jnp.zeros_like, params)
    updates, _ = opt_actor.update(zero, opt_actor.init(params), params)
    for name, layer in updates["params"].items():
        assert float(jnp.abs(layer["kernel"]).max()) > 0, name
        assert float(jnp.abs(layer["bias"]).max()) == 0, name


def test_glorot_uniform_initialisation_and_zero_biases():
    cfg = AgentConfig.for_agent("ddpg")
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    w = state.actor["params"]["Dense_1"]["kernel"]  # 128 x 200
    bound = math.sqrt(6 / (128 + 200))
    assert float(jnp.abs(w).max()) <= bound and float(jnp.abs(w).max()) > 0.95 * bound
    assert all(float(jnp.abs(layer["bias"]).max()) == 0 for layer in state.actor["params"].values())
    lecun = ddpg.agent_init(cfg.replace(init="lecun"), jax.random.PRNGKey(0)).actor["params"]["Dense_1"]["kernel"]
    assert float(jnp.abs(lecun).max()) > bound  # normal, not bounded


def test_critic_action_path_has_no_bias_and_takes_newtons():
    cfg = AgentConfig.for_agent("ddpg")
    state = ddpg.agent_init(cfg, jax.random.PRNGKey(0))
    assert "bias" not in state.critic["params"]["Dense_2"]  # the action path
    assert "bias" in ddpg.agent_init(cfg.replace(critic_action_bias=True), jax.random.PRNGKey(0)).critic[
        "params"]["Dense_2"]
    obs, act = jnp.ones((1, 5)), jnp.full((1, 1), 0.5)
    params = jax.tree_util.tree_map(lambda p: p[0], state.critic)
    in_newtons = Critic((128, 200), "glorot", FORCE_LIMIT, False).apply(params, obs, act)
    normalised = Critic((128, 200), "glorot", 1.0, False).apply(params, obs, act * FORCE_LIMIT)
    np.testing.assert_allclose(in_newtons, normalised, rtol=1e-6)
    with pytest.raises(ValueError, match="force limit"):
        ddpg.networks(cfg)


def test_paper_preset_has_matlab_semantics_and_fast_changes_four_values():
    paper = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent("ddpg")), "paper")
    ac = paper.agent_config
    assert (ac.grad_clip_method, ac.l2_regularisation, ac.init, ac.critic_action, ac.critic_action_bias) == (
        "per-parameter", 1e-4, "glorot", "newtons", False)
    assert paper.paper_average == "cumulative" and ac.ou_sigma == 0.4 and ac.noise == "ou"
    fast = apply_preset(paper, "fast")
    changed = {k for k, v in ac.flat().items() if v != fast.agent_config.flat()[k]}
    assert changed == {"terminal_value", "random_steps", "noise", "gaussian_sigma", "tau"}
    assert fast.initial == "anywhere"
