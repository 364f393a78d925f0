"""The guard of the track's ends (:mod:`invpend.envs.guard`, ``TrainConfig.track_guard``): it overrides only where
the cart could no longer stop, it keeps random commands' episodes on the track, and the agent stores the command
applied."""

from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from invpend.agents.config import AgentConfig
from invpend.envs.guard import MARGIN, guard
from invpend.envs.task import TaskConfig
from invpend.rig.params import PlantParams
from invpend.training.config import TrainConfig
from invpend.training.episode import init_carry, make_episode_fn

PLANT = PlantParams()


@pytest.mark.parametrize("x, v, guarded", [
    (0.0, 5.0, False),                          # room to stop
    (PLANT.track_limit - MARGIN - 0.1, 3.0, True),  # moving out, too close to stop
    (PLANT.track_limit - MARGIN - 0.1, -3.0, False),  # moving back in
    (-(PLANT.track_limit - MARGIN - 0.1), -3.0, True),
    (PLANT.track_limit - 1.0, 0.5, False),
])
def test_the_guard_overrides_only_where_the_cart_could_not_stop(x, v, guarded):
    command = jnp.array([0.3], jnp.float32)
    out = np.asarray(guard(command, jnp.array([x, v, 0.0, 0.0]), PLANT))
    assert out[0] == pytest.approx(-np.sign(v) if guarded else 0.3)


@cache
def random_episodes(track_guard: bool, episodes: int = 3):
    """Lengths of the first episodes of uniformly random commands from hanging, and the first one's pool."""
    steps = 1250
    ac = AgentConfig.for_agent("sac", random_steps=episodes * steps, replay_capacity=episodes * steps,
                               learning_starts=episodes * steps)
    cfg = TrainConfig(seed=0, task=TaskConfig(duration=steps * 0.02), agent_config=ac,
                      track_guard=track_guard)
    episode = jax.jit(make_episode_fn(cfg))
    carry, lengths = init_carry(cfg), []
    for _ in range(episodes):
        carry, stats = episode(carry)
        lengths.append(int(stats.length))
    return lengths, jax.device_get(carry.replay.data), int(carry.replay.size)


@pytest.mark.slow
def test_random_commands_stay_on_the_track_with_the_guard_and_leave_it_without():
    free, _, _ = random_episodes(False)
    guarded, data, size = random_episodes(True)
    assert all(n < 1250 for n in free), free
    assert guarded == [1250] * 3
    # the stored commands are the ones applied: some of them are the guard's full force
    actions = data.action[:size, 0]
    assert np.mean(np.abs(actions) == 1.0) > 0.01
    assert np.max(np.abs(data.obs[:size, 3])) < PLANT.track_limit


@pytest.mark.usefixtures("float64")  # the compiled guard compares on the same float64 states as the wrapper
def test_the_gymnasium_wrapper_keeps_random_actions_on_the_track_and_reports_what_it_applied():
    """``invpend.envs.gym_env.TrackGuard``, for other libraries: random actions' episodes run to their end with it
    and leave the track without it; where it acts, ``info["action"]`` is the compiled guard's command for that state."""
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import invpend
    from invpend.envs.gym_env import TrackGuard

    guarded, raw = (TrackGuard(gym.make(invpend.ENV_ID, initial="anywhere")),
                    gym.make(invpend.ENV_ID, initial="anywhere"))
    check_env(guarded.unwrapped)
    lengths, replaced = {}, 0
    for name, env in (("guarded", guarded), ("raw", raw)):
        rng, lengths[name] = np.random.default_rng(0), []
        for episode in range(3):
            env.reset(seed=episode)
            for steps in range(1, 1251):
                chosen = rng.uniform(-1, 1, 1).astype(np.float32)
                before = env.unwrapped.state.copy()
                _, _, terminated, truncated, info = env.step(chosen)
                if name == "guarded":
                    expected = np.asarray(guard(jnp.asarray(chosen), jnp.asarray(before), PLANT))
                    assert info["action"][0] == expected[0] and info["guarded"] == (expected[0] != chosen[0])
                    replaced += info["guarded"]
                if terminated or truncated:
                    lengths[name].append(steps)
                    break
    assert lengths["guarded"] == [1250] * 3 and max(lengths["raw"]) < 1250 and replaced > 0, lengths


def test_the_gymnasium_wrapper_takes_only_invpends_environment():
    import gymnasium as gym

    from invpend.envs.gym_env import TrackGuard
    from invpend.errors import InvalidValue

    with pytest.raises(InvalidValue, match="CartPoleSwingUpEnv"):
        TrackGuard(gym.make("Pendulum-v1"))


def test_on_a_short_rail_the_guard_leaves_the_cart_room_to_move():
    """A real rig's rail of 0.2 m either side: a fixed 0.2 m margin guarded every outward move from the centre; the
    margin is a quarter of a short rail, so a cart at 5 cm from the centre moving out at 0.1 m/s is left alone, and
    one that could no longer stop before the end is not."""
    rig = PlantParams(track_limit=0.2, force_limit=4.5, cart_mass=0.23, pole_mass=0.087)
    assert float(guard(np.float32(0.3), np.array([0.05, 0.1, 0.0, 0.0]), rig, xp=np)) == pytest.approx(0.3)
    assert float(guard(np.float32(0.3), np.array([0.12, 1.5, 0.0, 0.0]), rig, xp=np)) == -1.0
    # on the paper's rail the margin is the fixed one
    assert float(guard(np.float32(0.3), np.array([3.5 - MARGIN - 0.01, 1.0, 0.0, 0.0]), PlantParams(), xp=np)) == -1.0


def test_a_policy_behind_the_guard_is_judged_predicted_and_simulated_with_it(tmp_path):
    """``policy_guard``: the policy file records the guard's numbers; its numpy predict, its call as a controller and
    its JAX law all apply the guard to the network's command, and the suite judges that controller."""
    from invpend.controllers.policy import load_policy, save_policy
    from invpend.envs.guard import guard_record
    from invpend.errors import InvalidValue

    with pytest.raises(InvalidValue, match="track_guard"):
        TrainConfig(policy_guard=True)
    rail = PlantParams(track_limit=0.4)
    cfg = TrainConfig(seed=3, track_guard=True, policy_guard=True, plant=rail)
    actor = jax.device_get(init_carry(cfg).agent.actor)
    save_policy(tmp_path, cfg.agent, rail.force_limit, actor, guard=guard_record(rail))
    policy = load_policy(tmp_path)
    assert policy.guard == guard_record(rail) and policy.guard["margin"] == pytest.approx(0.1)
    bare = load_policy(tmp_path)
    bare._guarded = None
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(-0.4, 0.4, 400), rng.uniform(-3, 3, 400), rng.uniform(-3, 3, 400),
                              rng.uniform(-5, 5, 400)])
    obs = np.column_stack([np.sin(states[:, 2]), np.cos(states[:, 2]), states[:, 3], states[:, 0], states[:, 1]])
    guarded, raw = policy.predict(obs)[0][:, 0], bare.predict(obs)[0][:, 0]
    expected = np.asarray(guard(jnp.asarray(raw), jnp.asarray(states.T), rail))
    np.testing.assert_allclose(guarded, expected, atol=1e-6)
    assert 20 < np.sum(guarded != raw) < 400  # the guard acts where the cart could no longer stop, only there
    law = jax.jit(policy.law())
    forces = np.array([float(law(policy.initial_memory(), jnp.asarray(s))[1]) for s in states[:50]])
    called = np.array([policy(0.0, s) for s in states[:50]])
    np.testing.assert_allclose(forces, guarded[:50] * rail.force_limit, atol=1e-4)
    np.testing.assert_allclose(called, guarded[:50] * rail.force_limit, atol=1e-4)
