"""Every registered agent keeps the interface's promises (:class:`invpend.agents.interface.Agent`), and TD3's
and SAC's own parts do what their papers say."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend import agents
from invpend.agents import AGENTS, sac, td3
from invpend.agents.config import SECTIONS, AgentConfig
from invpend.agents.interface import policy_network
from invpend.agents.replay import Transitions
from invpend.errors import InvalidValue
from invpend.rig.params import PlantParams

pytestmark = pytest.mark.usefixtures("float64")

FORCE_LIMIT = PlantParams().force_limit


def batch(n=16, seed=0):
    rng = np.random.default_rng(seed)
    f = lambda *shape: jnp.asarray(rng.normal(size=shape), jnp.float32)  # noqa: E731
    return Transitions(f(n, 5), jnp.clip(f(n, 1), -1, 1), f(n), f(n, 5), jnp.zeros(n, jnp.float32))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(AGENTS))
def test_an_agent_acts_updates_and_gives_a_policy_of_one_shape(name):
    agent, cfg = agents.get(name), AgentConfig.for_agent(name, minibatch=16)
    nets = agent.networks(cfg, FORCE_LIMIT)
    state = agent.init(cfg, jax.random.PRNGKey(0))
    explore = agent.episode_start(agent.exploration(cfg, FORCE_LIMIT))
    obs = jnp.ones(5, jnp.float32)
    act = jax.jit(lambda key: agent.act(cfg, nets, state, explore, obs, key, 0.02)[0])
    actions = [act(jax.random.PRNGKey(k)) for k in range(20)]
    assert all(a.shape == (1,) and a.dtype == jnp.float32 and -1 <= float(a[0]) <= 1 for a in actions)
    assert len({float(a[0]) for a in actions}) > 1  # it explores

    new, metrics = jax.jit(lambda s, b, k: agent.update(cfg, nets, s, b, k))(state, batch(), jax.random.PRNGKey(1))
    assert jax.tree_util.tree_structure(new) == jax.tree_util.tree_structure(state)
    assert int(new.updates) == 1 and all(np.isfinite(float(v)) for v in metrics.values())

    policy = agent.policy(new)
    reference = policy_network(cfg).init(jax.random.PRNGKey(0), obs[None])
    assert jax.tree_util.tree_map(jnp.shape, policy) == jax.tree_util.tree_map(jnp.shape, reference)
    a = policy_network(cfg).apply(policy, obs[None])
    assert a.shape == (1, 1) and abs(float(a[0, 0])) <= 1
    assert np.isfinite(float(agent.q0(nets, new, obs)))


def test_sac_policy_is_the_squashed_mean():
    cfg = AgentConfig.for_agent("sac")
    nets = sac.networks(cfg, FORCE_LIMIT)
    state = sac.init(cfg, jax.random.PRNGKey(3))
    obs = jnp.asarray(np.random.default_rng(0).normal(size=(32, 5)), jnp.float32)
    mean, _ = nets.actor.apply(state.actor, obs)
    np.testing.assert_allclose(policy_network(cfg).apply(sac.policy(state), obs), jnp.tanh(mean), atol=1e-6)


def test_sac_log_probability_is_the_squashed_gaussian_density():
    cfg = AgentConfig.for_agent("sac")
    nets = sac.networks(cfg, FORCE_LIMIT)
    state = sac.init(cfg, jax.random.PRNGKey(0))
    obs = jnp.ones((1, 5), jnp.float32)
    action, log_prob = sac.sample(nets, state.actor, obs, jax.random.PRNGKey(5))
    mean, log_std = (float(v[0, 0]) for v in nets.actor.apply(state.actor, obs))
    u, std = math.atanh(float(action[0, 0])), math.exp(log_std)
    density = -0.5 * ((u - mean) / std) ** 2 - math.log(std * math.sqrt(2 * math.pi)) - math.log(1 - math.tanh(u) ** 2)
    assert float(log_prob[0]) == pytest.approx(density, abs=1e-3)


@pytest.mark.slow
def test_sac_lowers_alpha_while_the_policy_is_more_random_than_its_target():
    cfg = AgentConfig.for_agent("sac", target_entropy=-1.0)
    nets = sac.networks(cfg, FORCE_LIMIT)
    state = sac.init(cfg, jax.random.PRNGKey(0))
    # a wide policy (std 0.8 before the tanh, nearly uniform after it): entropy near log 2, above -1
    last = state.actor["params"]["Dense_2"]
    wide = {"params": {**state.actor["params"], "Dense_2": {"kernel": last["kernel"] * 0,
                                                            "bias": jnp.array([0.0, math.log(0.8)], jnp.float32)}}}
    update = jax.jit(lambda s: sac.update(cfg, nets, s, batch(), jax.random.PRNGKey(1))[0])
    new = update(state._replace(actor=wide))
    assert float(new.log_alpha) < float(state.log_alpha)
    # a narrow one (log std -10): entropy far below -1, alpha rises
    narrow = {"params": {**wide["params"], "Dense_2": {"kernel": last["kernel"] * 0,
                                                       "bias": jnp.array([0.0, -10.0], jnp.float32)}}}
    new = update(state._replace(actor=narrow))
    assert float(new.log_alpha) > float(state.log_alpha)


@pytest.mark.slow
def test_td3_updates_actor_and_targets_every_second_step_and_the_critics_every_step():
    cfg = AgentConfig.for_agent("td3", tau=0.5)
    nets = td3.AGENT.networks(cfg, FORCE_LIMIT)
    s0 = td3.AGENT.init(cfg, jax.random.PRNGKey(0))
    step = jax.jit(lambda s, k: td3.update(cfg, nets, s, batch(), k))
    s1, m1 = step(s0, jax.random.PRNGKey(1))
    s2, m2 = step(s1, jax.random.PRNGKey(2))

    def same(a, b):
        return all(bool(jnp.array_equal(x, y)) for x, y in zip(jax.tree_util.tree_leaves(a),
                                                               jax.tree_util.tree_leaves(b), strict=True))

    assert not same(s1.critic, s0.critic) and not same(s2.critic, s1.critic)
    assert same(s1.actor, s0.actor) and same(s1.actor_target, s0.actor_target) and same(s1.critic_target,
                                                                                         s0.critic_target)
    assert float(m1["actor_loss"]) == 0.0
    assert not same(s2.actor, s1.actor) and not same(s2.actor_target, s1.actor_target)
    assert not same(s2.critic_target, s1.critic_target) and float(m2["actor_loss"]) != 0.0


def test_registered_defaults():
    assert AgentConfig.for_agent("ddpg").n_critics == 1
    td3_cfg = AgentConfig.for_agent("td3")
    assert (td3_cfg.twin_critics, td3_cfg.target_smoothing, td3_cfg.policy_delay, td3_cfg.noise,
            td3_cfg.gaussian_sigma, td3_cfg.small_pool) == (True, True, 2, "gaussian", 0.1, False)
    assert AgentConfig.for_agent("sac").n_critics == 2


@pytest.mark.parametrize("agent, changes, needle", [
    ("sac", {"target_smoothing": True}, "target_smoothing does not apply to agent sac"),
    ("sac", {"noise": "gaussian"}, "noise does not apply"),
    ("ddpg", {"entropy_coefficient": 0.5}, "read by sac"),
    ("td3", {"target_update_every": 3}, "does not apply to agent td3"),
])
def test_a_setting_the_agent_does_not_read_is_refused(agent, changes, needle):
    with pytest.raises(InvalidValue, match=needle):
        AgentConfig.for_agent(agent, **changes)


@pytest.mark.parametrize("agent, bad", [("ddpg", {"updates_per_step": 0}), ("td3", {"policy_delay": 1.5}),
                                        ("sac", {"entropy_coefficient": 0.0}), ("sac", {"target_entropy": math.inf}),
                                        ("ddpg", {"noise": "pink"}), ("td3", {"smoothing_clip": -1.0})])
def test_bad_agent_values(agent, bad):
    """A shared hyperparameter and an agent's own are checked alike, by the dataclass that holds them."""
    with pytest.raises(InvalidValue, match=next(iter(bad))):
        AgentConfig.for_agent(agent, **bad)


@pytest.mark.parametrize("name", list(AGENTS))
def test_each_agent_has_one_dataclass_of_its_hyperparameters(name):
    """An agent's configuration is one dataclass, the shared hyperparameters and its sections' with its own, each read
    as a field and set by its name; a name only another agent reads is not there."""
    from invpend.agents.config import hyperparameters

    cfg = AgentConfig.for_agent(name)
    assert type(cfg) is hyperparameters(name) and isinstance(cfg, AgentConfig)
    flat = cfg.flat()
    sections = {f.name for section in SECTIONS.values() for f in dataclasses.fields(section)}
    assert sections <= {f.name for f in dataclasses.fields(AgentConfig)} <= set(flat)
    assert all(cfg.value(k) == v == getattr(cfg, k) for k, v in flat.items())
    assert cfg.replace(small_pool=True, discount=0.9).flat() == {**flat, "small_pool": True, "discount": 0.9}
    others = {"ddpg": "policy_delay", "improved-ddpg": "entropy_coefficient", "td3": "target_update_every",
              "sac": "noise"}[name]
    assert others not in flat and not hasattr(cfg, others)
    with pytest.raises(InvalidValue, match=f"no hyperparameter {others!r}"):
        cfg.value(others)
    with pytest.raises(InvalidValue, match=f"{others} does not apply"):
        cfg.replace(**{others: 1})


@pytest.mark.parametrize("name", list(AGENTS))
def test_every_preset_applies_to_every_agent(name):
    from invpend.training.config import TrainConfig
    from invpend.training.presets import PRESETS, apply_preset, efficient_changes, identify

    base = TrainConfig(agent_config=AgentConfig.for_agent(name))
    for preset in PRESETS:
        cfg = apply_preset(base, preset)  # a preset sets only what the agent reads
        assert identify(cfg) == preset
    efficient, fast = apply_preset(base, "efficient"), apply_preset(base, "fast")
    assert efficient.agent_config == fast.agent_config.replace(**efficient_changes(name))
    assert efficient.initial == "anywhere" and efficient.track_guard and not fast.track_guard
    assert efficient.agent_config.hidden == (64, 64) and fast.agent_config.hidden == (128, 200)
    # TD3's actor learns every second update; layer norm only for DDPG's single critic (it broke improved DDPG's)
    assert efficient.agent_config.updates_per_step == (2 if name == "td3" else 1)
    assert efficient.agent_config.critic_layer_norm == (name == "ddpg")
    assert (fast.agent_config.flat().get("noise") == "gaussian") == (name != "sac")
    hardware = apply_preset(base, "hardware")
    assert hardware.agent_config == fast.agent_config.replace(past_commands=3) and hardware.validate_on == "randomised"
    assert hardware.eval_every == 1 and hardware.patience == 50  # scored every episode, trained on 50 after the best
    assert hardware.randomize_from == "success"  # the swing-up learnt on the nominal plant first
    from invpend.runs.config_file import resolve

    assert resolve("sac", "hardware", stop="none").patience == 0  # its patience belongs to the success rule
    assert resolve("sac", "hardware", patience=7).patience == 7
    drawn = {n for n, _, _ in hardware.randomization}
    assert {"actuator_lag", "coulomb_friction", "force_deadband", "x_resolution", "theta_counts",
            "pivot_friction", "action_delay", "obs_noise"} <= drawn and hardware.estimates_velocities
