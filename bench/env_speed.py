"""Environment steps per second, three ways, against Gymnasium's MuJoCo ``InvertedPendulum-v5`` in the same
run (needs the 'compare' and 'functional' extras):

- the single Gymnasium environment, ``gym.make(invpend.ENV_ID)`` (the numba-compiled plant);
- the native vector environment, ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` (the JAX
  plant, vmapped);
- the functional gymnax environment, vmapped over the copies and scanned over the steps in one program.

    python bench/env_speed.py [--steps 20000] [--num-envs 64] [--repeats 3]

Each figure is the best of ``--repeats`` runs, the rows interleaved so that the machine's load falls on all
alike; the ratios are what to compare across machines.
"""

from __future__ import annotations

import time

import gymnasium as gym
import harness
import numpy as np

import invpend


def single(env_id: str, steps: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    env.step(action)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector(num_envs: int, steps: int) -> float:
    envs = gym.make_vec(invpend.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    actions = np.zeros((num_envs, 1), np.float32)
    envs.step(actions)
    calls = max(steps // num_envs, 50)
    start = time.perf_counter()
    for _ in range(calls):
        envs.step(actions)
    return calls * num_envs / (time.perf_counter() - start)


def functional(num_envs: int, steps: int):
    import jax

    from invpend.envs.gymnax_env import CartPoleSwingUp

    env = CartPoleSwingUp()
    params = env.default_params
    length = max(steps // num_envs, 50)

    def rollout(key):
        _, state = env.reset(key, params)

        def body(state, k):
            # random actions: with a constant start and constant actions XLA would fold the whole rollout
            action = jax.random.uniform(k, (1,), minval=-1.0, maxval=1.0)
            _, state, reward, _, _, _ = env.step(k, state, action, params)
            return state, reward

        return jax.lax.scan(body, state, jax.random.split(key, length))[1]

    run = jax.jit(jax.vmap(rollout))
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    run(keys).block_until_ready()
    start = time.perf_counter()
    run(keys).block_until_ready()
    return length * num_envs / (time.perf_counter() - start)


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n = args.num_envs
    rows = {"InvertedPendulum-v5 (MuJoCo)": lambda: single("InvertedPendulum-v5", args.steps),
            f"{invpend.ENV_ID}, single": lambda: single(invpend.ENV_ID, args.steps),
            f"vector environment, N = {n}": lambda: vector(n, args.steps * 10),
            f"functional (gymnax), vmap N = {n}, float32": lambda: functional(n, args.steps * 10)}
    best = {name: 0.0 for name in rows}
    for _ in range(args.repeats):
        for name, measure in rows.items():
            best[name] = max(best[name], measure())
    reference = best["InvertedPendulum-v5 (MuJoCo)"]
    ours = best[f"{invpend.ENV_ID}, single"]
    print(harness.head("environment", "steps/s:", "× InvertedPendulum-v5:", "× our single env:"))
    for name, rate in best.items():
        print(harness.row(name, f"{rate:,.0f}", f"{rate / reference:.2f}", f"{rate / ours:.1f}"))


if __name__ == "__main__":
    main()
