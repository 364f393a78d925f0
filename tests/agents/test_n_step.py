"""n-step returns: the minibatch's sums against a direct computation over the pool's episodes, the target's
discount, one-step runs unchanged, and an n-step run that resumes exactly."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from run_files import interrupt_after, progress_without_wall

from invpend.agents.actor_critic import td_target
from invpend.agents.config import AgentConfig
from invpend.agents.replay import Transitions, init_replay, replay_add, replay_init, replay_sample_n_step
from invpend.envs.task import OBS_DIM
from invpend.errors import InvalidValue

pytestmark = pytest.mark.usefixtures("float64")

GAMMA = 0.9


def filled_ring(capacity, episodes):
    """A pool with ``ends`` of ``capacity`` that was given ``episodes`` (lengths; a negative length ends by
    leaving the track, the last one is still running) in order. Transition g (counting from 0 over all
    episodes) has reward g + 1 and observation (g, ...)."""
    buf = replay_init(capacity, OBS_DIM, ends=True)
    flat = []  # (g, last, terminal)
    for e, n in enumerate(episodes):
        running = e == len(episodes) - 1
        for k in range(abs(n)):
            end = k == abs(n) - 1 and not running
            flat.append((len(flat), end, end and n < 0))
    for g, last, terminal in flat:
        obs = jnp.full(OBS_DIM, float(g), jnp.float32)
        buf = replay_add(buf, Transitions(obs, jnp.zeros(1), jnp.float32(g + 1), obs + 1.0, jnp.float32(terminal),
                                          last=jnp.float32(last)))
    return buf, flat


def expected(g, flat, steps):
    """The n-step reward, horizon, the index whose next observation ends it, and its terminal flag."""
    total, h = 0.0, 0
    for k in range(steps):
        if g + k >= len(flat):  # beyond the newest transition
            break
        total += GAMMA**k * (g + k + 1)
        h += 1
        if flat[g + k][1]:
            break
    end = g + h - 1
    return total, h, end, flat[end][2]


@pytest.mark.parametrize("steps", [1, 3, 5])
def test_each_drawn_sum_stops_at_its_episodes_end_and_at_the_newest_transition(steps):
    # 23 transitions in a ring of 16: the oldest 7 are overwritten, the newest episode is still running
    buf, flat = filled_ring(16, [5, -4, 6, 3, 5])
    batch = replay_sample_n_step(buf, jax.random.PRNGKey(0), 400, steps, GAMMA)
    seen = set()
    for obs, r, h, nxt, term in zip(*map(np.asarray, (batch.obs, batch.reward, batch.horizon, batch.next_obs,
                                                      batch.terminal)), strict=True):
        g = int(obs[0])
        assert g >= len(flat) - 16, "only transitions still in the pool are drawn"
        total, horizon, end, terminal = expected(g, flat, steps)
        assert (h, float(term)) == (horizon, float(terminal)), g
        np.testing.assert_allclose(r, total, rtol=1e-6)
        assert nxt[0] == end + 1
        seen.add(g)
    assert len(seen) == 16
    if steps > 1:  # the draws cover every case: cut by an episode's end, by termination, by the newest transition
        hs = np.asarray(batch.horizon)
        assert hs.min() == 1 and hs.max() == steps


def test_the_target_discounts_the_value_by_gamma_to_the_horizon():
    cfg = AgentConfig.for_agent("td3", discount=GAMMA, terminal_value=-50.0)
    batch = Transitions(jnp.zeros((3, 5)), jnp.zeros((3, 1)), jnp.array([1.0, 2.0, 3.0]), jnp.zeros((3, 5)),
                        jnp.array([0.0, 1.0, 0.0]), horizon=jnp.array([1, 2, 3]))
    y = td_target(cfg, batch, jnp.array([10.0, 10.0, 10.0]))
    np.testing.assert_allclose(y, [1 + GAMMA * 10, 2 - GAMMA**2 * 50, 3 + GAMMA**3 * 10], rtol=1e-6)
    one_step = batch._replace(horizon=None)
    np.testing.assert_allclose(td_target(cfg, one_step, jnp.full(3, 10.0)), [1 + 9, 2 - 45, 3 + 9], rtol=1e-6)


def test_one_step_pools_keep_no_episode_ends():
    assert init_replay(AgentConfig.for_agent("sac")).data.last is None
    assert init_replay(AgentConfig.for_agent("sac", n_step=3)).data.last is not None


@pytest.mark.parametrize("bad", [0, 2.5, True])
def test_bad_n_step_is_refused(bad):
    with pytest.raises(InvalidValue, match="n_step must be a whole number from 1 to 1,000"):
        AgentConfig.for_agent("sac", n_step=bad)


@pytest.mark.slow
@pytest.mark.parametrize("agent", ["improved-ddpg", "sac"])
def test_an_n_step_run_learns_finite_values_and_resumes_exactly(agent, tmp_path):
    from invpend.envs.task import TaskConfig
    from invpend.runs.config_file import resolve
    from invpend.runs.runner import train

    cfg = resolve(agent, "fast", max_episodes=4, stop="none", checkpoint_every=1, seed=1)
    cfg = cfg.replace(eval_every=0, task=TaskConfig(duration=4),
                      agent_config=cfg.agent_config.replace(random_steps=300, n_step=3, pool_splits=4))
    whole = train(cfg, tmp_path / "whole")
    assert len(whole.rows) == 4 and all(np.isfinite(r["q0"]) for r in whole.rows)

    train(cfg, tmp_path / "stopped", callback=interrupt_after(2))
    train(cfg, tmp_path / "stopped", resume=True)
    assert progress_without_wall(tmp_path / "whole/progress.csv") == progress_without_wall(
        tmp_path / "stopped/progress.csv")
