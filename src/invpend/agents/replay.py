"""Experience pools as fixed-shape JAX arrays, so that storing and sampling run inside the compiled
episode.

- :class:`Replay`, the main pool: a FIFO ring buffer of transitions.
- :class:`SmallPools`, the paper's "recursive small experience pool" (section 3.1). The paper gives
  only its idea: the experience pool is divided into n small pools, an evaluation function scores each,
  the effective experience is stored in a new small pool, and all the effective experience is extracted
  for network updates. Our interpretation (*ours*, explained in ``docs/task.md``):

  1. At each episode's end, that episode's transitions (the newest part of the main pool) are split
     into ``n`` consecutive small pools of (nearly) equal length.
  2. The evaluation function scores each small pool: its mean reward.
  3. A small pool whose score is at least the running median of all scores seen so far (these
     included) is copied into the *effective pool*.
  4. The effective pool holds whole small pools up to a fixed capacity (1e5 transitions). When it is
     full it settles recursively: its small pools are re-scored and the lowest-scoring one is dropped
     (not the oldest) to make room, if the newcomer scores higher; otherwise the newcomer is dropped.
  5. Each minibatch draws a fraction rho of its transitions from the effective pool and the rest from
     the main pool; from the main pool alone while the effective pool holds less than a minibatch.
"""

from __future__ import annotations

from typing import NamedTuple

from invpend._jax import jax, jnp
from invpend.agents.config import AgentConfig


class Transitions(NamedTuple):
    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminal: jax.Array  # 1.0 where the episode terminated (left the track); truncation is not terminal
    last: jax.Array | None = None
    """1.0 where the transition is its episode's last (terminated or truncated); kept only for n-step returns."""
    horizon: jax.Array | None = None
    """In an n-step minibatch: the steps each ``reward`` sums, so that the target bootstraps gamma^horizon times
    the value at ``next_obs``. None: one step."""


def empty_transitions(shape: tuple[int, ...], obs_dim: int, ends: bool = False) -> Transitions:
    """Zeros for ``shape`` transitions; ``ends``: with the :attr:`Transitions.last` flags."""
    f = jnp.float32
    return Transitions(
        jnp.zeros(shape + (obs_dim,), f), jnp.zeros(shape + (1,), f), jnp.zeros(shape, f),
        jnp.zeros(shape + (obs_dim,), f), jnp.zeros(shape, f), jnp.zeros(shape, f) if ends else None,
    )


class Replay(NamedTuple):
    data: Transitions
    pointer: jax.Array
    size: jax.Array

    @property
    def capacity(self) -> int:
        return self.data.reward.shape[-1]


def replay_init(capacity: int, obs_dim: int, ends: bool = False) -> Replay:
    return Replay(empty_transitions((capacity,), obs_dim, ends), jnp.int32(0), jnp.int32(0))


def replay_add(buf: Replay, t: Transitions) -> Replay:
    data = jax.tree_util.tree_map(lambda a, v: a.at[buf.pointer].set(jnp.asarray(v, a.dtype)), buf.data, t)
    cap = buf.capacity
    return Replay(data, (buf.pointer + 1) % cap, jnp.minimum(buf.size + 1, cap))


def replay_sample(buf: Replay, key, n: int) -> Transitions:
    idx = jax.random.randint(key, (n,), 0, jnp.maximum(buf.size, 1))
    return jax.tree_util.tree_map(lambda a: a[idx], buf.data)


def replay_sample_n_step(buf: Replay, key, n: int, steps: int, discount: float) -> Transitions:
    """``n`` transitions drawn as :func:`replay_sample` draws them, each with the discounted sum of its next
    ``steps`` rewards (``horizon`` of them: fewer where its episode ends, or the pool's newest transition comes,
    first) and the ``next_obs`` and ``terminal`` of the last one summed. Needs a pool with ``last`` flags."""
    d, cap = buf.data, buf.capacity
    assert d.last is not None, "n-step sampling needs a pool that stores the episodes' last flags"
    idx = jax.random.randint(key, (n,), 0, jnp.maximum(buf.size, 1))
    ahead = (buf.pointer - 1 - idx) % cap  # transitions stored after idx: the ring runs oldest to newest
    offsets = jnp.arange(steps)
    at = (idx[:, None] + offsets[None, :]) % cap
    last = d.last[at]
    ended_before = (jnp.cumsum(last, axis=1) - last) > 0
    summed = (offsets[None, :] <= ahead[:, None]) & ~ended_before
    weights = jnp.asarray([discount**k for k in range(steps)], jnp.float32)
    reward = jnp.sum(jnp.where(summed, weights * d.reward[at], 0.0), axis=1)
    horizon = jnp.sum(summed, axis=1).astype(jnp.int32)
    final = at[jnp.arange(n), horizon - 1]
    return Transitions(d.obs[idx], d.action[idx], reward, d.next_obs[final], d.terminal[final], horizon=horizon)


class SmallPools(NamedTuple):
    """The effective pool: ``slots`` small pools of up to ``slot_size`` transitions each."""

    data: Transitions  # leaves of shape (slots, slot_size, ...)
    length: jax.Array  # (slots,) int32: transitions held by each slot, 0 if empty
    score: jax.Array  # (slots,) float32
    history: jax.Array  # (history,) float32 scores seen so far, NaN where unused (a ring when full)
    ranked: jax.Array  # (history,) the same scores sorted ascending, +inf where unused: the median in O(1)
    history_count: jax.Array  # int32: scores seen so far


def pools_init(capacity: int, slot_size: int, history: int, obs_dim: int) -> SmallPools:
    slots = max(1, capacity // slot_size)
    return SmallPools(
        empty_transitions((slots, slot_size), obs_dim),
        jnp.zeros(slots, jnp.int32),
        jnp.full(slots, -jnp.inf, jnp.float32),
        jnp.full(history, jnp.nan, jnp.float32),
        jnp.full(history, jnp.inf, jnp.float32),
        jnp.int32(0),
    )


def pools_size(p: SmallPools):
    return jnp.sum(p.length)


def evaluate_small_pool(rewards, length):
    """The evaluation function: a small pool's mean reward (-inf for an empty one)."""
    mask = jnp.arange(rewards.shape[-1]) < length[..., None]
    total = jnp.sum(jnp.where(mask, rewards, 0.0), axis=-1)
    return jnp.where(length > 0, total / jnp.maximum(length, 1), -jnp.inf).astype(jnp.float32)


def split_episode(episode: Transitions, length, n: int, slot_size: int):
    """Split an episode's first ``length`` transitions into ``n`` consecutive small pools.

    :return: (chunks with leaves (n, slot_size, ...), chunk lengths (n,))
    """
    i = jnp.arange(n)
    starts = (i * length) // n
    ends = ((i + 1) * length) // n
    lengths = (ends - starts).astype(jnp.int32)
    steps = episode.reward.shape[0]
    idx = jnp.clip(starts[:, None] + jnp.arange(slot_size)[None, :], 0, steps - 1)
    return jax.tree_util.tree_map(lambda a: a[idx], episode), lengths


def _ranked_remove(ranked, values):
    """``ranked`` without one occurrence of each finite value of ``values`` (those are in it)."""

    def remove(i, r):
        at = jnp.searchsorted(r, values[i], side="left")
        shifted = jnp.concatenate([r[1:], jnp.full(1, jnp.inf, r.dtype)])
        return jnp.where(jnp.isfinite(values[i]) & (jnp.arange(r.shape[0]) >= at), shifted, r)

    return jax.lax.fori_loop(0, values.shape[0], remove, ranked)


def _ranked_insert(ranked, values):
    """``ranked`` with the finite ``values`` merged in, still sorted (room for them is ensured by the caller).
    A merge by ranks: each old element moves up by the new ones below it, each new one by the old ones."""
    new = jnp.sort(jnp.where(jnp.isfinite(values), values, jnp.inf))
    size, n = ranked.shape[0], new.shape[0]
    to_old = jnp.arange(size) + jnp.searchsorted(new, ranked, side="left")
    to_new = jnp.arange(n) + jnp.searchsorted(ranked, new, side="right")
    merged = jnp.full(size + n, jnp.inf, ranked.dtype).at[to_old].set(ranked).at[to_new].set(new)
    return merged[:size]


def _ranked_median(ranked, count):
    """The median of the first ``count`` entries of ``ranked``, computed as ``jnp.nanmedian`` computes it."""
    lo = ranked[jnp.maximum(count - 1, 0) // 2]
    hi = ranked[count // 2]
    return jnp.where(count > 0, lo * 0.5 + hi * 0.5, jnp.nan)


def pools_settle(p: SmallPools, episode: Transitions, length, n: int) -> tuple[SmallPools, jax.Array]:
    """Steps 1-4 of the module doc for one finished episode. Returns the pools and how many small
    pools were accepted into the effective pool."""
    slot_size = p.data.reward.shape[1]
    chunks, lengths = split_episode(episode, length, n, slot_size)
    scores = evaluate_small_pool(chunks.reward, lengths)
    valid = lengths > 0
    # Record the new scores in the history, then take the running median over all seen so far. The sorted copy
    # makes the median a lookup: sorting the whole history every episode (1e5 entries) cost more than short
    # episodes themselves.
    hist_len = p.history.shape[0]
    order = jnp.cumsum(valid) - 1
    positions = jnp.where(valid, (p.history_count + order) % hist_len, hist_len)  # hist_len: dropped
    overwritten = jnp.where(valid, p.history.at[positions].get(mode="fill", fill_value=jnp.nan), jnp.nan)
    ranked = jax.lax.cond(jnp.any(jnp.isfinite(overwritten)), _ranked_remove, lambda r, _: r, p.ranked, overwritten)
    ranked = _ranked_insert(ranked, jnp.where(valid, scores, jnp.inf))
    history = p.history.at[positions].set(scores, mode="drop")
    count = p.history_count + jnp.sum(valid).astype(jnp.int32)
    median = _ranked_median(ranked, jnp.minimum(count, hist_len))
    accept = valid & (scores >= median)

    def insert(k, state):
        pools, accepted = state
        # Re-score what the pool holds (the evaluation function applied again) before choosing.
        current = evaluate_small_pool(pools.data.reward, pools.length)
        empty = pools.length == 0
        has_empty = jnp.any(empty)
        target = jnp.where(has_empty, jnp.argmax(empty), jnp.argmin(current))
        do = accept[k] & (has_empty | (scores[k] > current[target]))
        data = jax.tree_util.tree_map(
            lambda slots, c: slots.at[target].set(jnp.where(do, c[k], slots[target])), pools.data, chunks
        )
        pools = pools._replace(
            data=data,
            length=pools.length.at[target].set(jnp.where(do, lengths[k], pools.length[target])),
            score=current.at[target].set(jnp.where(do, scores[k], current[target])),
        )
        return pools, accepted + do.astype(jnp.int32)

    p = p._replace(history=history, ranked=ranked, history_count=count)
    p, accepted = jax.lax.fori_loop(0, n, insert, (p, jnp.int32(0)))
    return p, accepted


def pools_sample(p: SmallPools, key, n: int) -> Transitions:
    """``n`` transitions drawn uniformly from all those the effective pool holds."""
    k_slot, k_idx = jax.random.split(key)
    weights = p.length.astype(jnp.float32)
    weights = jnp.where(jnp.sum(weights) > 0, weights, jnp.ones_like(weights))
    slot = jax.random.choice(k_slot, weights.shape[0], (n,), p=weights / jnp.sum(weights))
    within = jax.random.randint(k_idx, (n,), 0, jnp.maximum(p.length[slot], 1))
    return jax.tree_util.tree_map(lambda a: a[slot, within], p.data)


def init_replay(cfg: AgentConfig) -> Replay:
    """The main pool of ``cfg``'s capacity (with episode ends for n-step returns)."""
    return replay_init(cfg.replay_capacity, cfg.obs_dim, ends=cfg.n_step > 1)


def init_pools(cfg: AgentConfig, episode_steps: int) -> SmallPools:
    """The small pools of ``cfg`` (a token pool without ``small_pool``: the state's shape stays uniform)."""
    slot = -(-episode_steps // cfg.pool_splits)
    if not cfg.small_pool:
        return pools_init(slot, slot, 1, cfg.obs_dim)
    return pools_init(cfg.pool_capacity, slot, cfg.pool_history, cfg.obs_dim)


def sample_minibatch(cfg: AgentConfig, replay: Replay, pools: SmallPools | None, key) -> Transitions:
    """A minibatch from the main pool, with ``pool_draws`` of it from the effective pool once that
    holds at least a minibatch."""
    k_main, k_pool = jax.random.split(key)
    if cfg.n_step > 1:
        main = replay_sample_n_step(replay, k_main, cfg.minibatch, cfg.n_step, cfg.discount)
    else:
        main = replay_sample(replay, k_main, cfg.minibatch)
    if cfg.pool_draws == 0 or pools is None:
        return main
    extra = pools_sample(pools, k_pool, cfg.pool_draws)
    if cfg.n_step > 1:
        extra = extra._replace(horizon=jnp.ones(cfg.pool_draws, jnp.int32))
    ready = pools_size(pools) >= cfg.minibatch
    keep = cfg.minibatch - cfg.pool_draws
    return jax.tree_util.tree_map(
        lambda m, e: jnp.concatenate([m[:keep], jnp.where(ready, e, m[keep:])]), main, extra
    )
