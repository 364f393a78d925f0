"""Training throughput: environment steps per second with one gradient update per step, invpend's
compiled episode against Stable-Baselines3's TD3 and SBX's (Stable-Baselines-JAX) TD3 and SAC on the same
environment, with the same hidden layers (128, 200) and minibatch (128), one core each, side by side in one run.

    python bench/throughput.py [--steps 2500]      # needs the 'compare' extra for SB3 and SBX
    python bench/throughput.py --against b1c8277   # also another commit's trainer, in the same run
    python bench/throughput.py --losses            # what logging the losses costs: each agent with and without

With ``--against`` the other commit is checked out into a temporary worktree and each trainer's rate is measured
in its own process, ours and theirs alternating three times; the best of each is kept, which is what the
machine's noise leaves least disturbed.

The track is made endless for the measurement so that every episode runs its full length on both
sides; the ratio is what carries to another machine.
"""

from __future__ import annotations

import argparse
import time

import harness

from invpend.host.xla import single_threaded  # noqa: E402  (light: no JAX yet)

single_threaded()  # before JAX is imported


def invpend_steps_per_second(agent: str, episodes: int = 2, **options) -> float:
    import jax

    with jax.enable_x64(True):  # as the trainer runs the episode
        return _episode_rate(agent, episodes, **options)


def losses_cost(agents=("ddpg", "improved-ddpg", "td3", "sac"), rounds: int = 5) -> list[tuple[str, float, float]]:
    """(agent, best rate with the losses logged, best rate without), the two measured alternately in this process:
    the best of each is what the machine's noise leaves least disturbed."""
    rows = []
    for agent in agents:
        rates = {True: [], False: []}
        for _ in range(rounds):
            for logged in (True, False):
                rates[logged].append(invpend_steps_per_second(agent, log_losses=logged))
        rows.append((agent, max(rates[True]), max(rates[False])))
    return rows


def _episode_rate(agent: str, episodes: int, **options) -> float:
    import jax

    try:
        from invpend.agents.config import AgentConfig
    except ImportError:  # a commit from before the agent interface (``--against``)
        from invpend.agents.ddpg import AgentConfig
    from invpend.rig.params import PlantParams
    from invpend.training.config import TrainConfig
    from invpend.training.episode import init_carry, make_episode_fn

    cfg = TrainConfig(agent_config=AgentConfig.for_agent(agent), plant=PlantParams(track_limit=1e9))
    fn = jax.jit(make_episode_fn(cfg, **options))
    carry = init_carry(cfg)
    carry, stats = fn(carry)  # compile, and fill the pool past learning_starts
    jax.block_until_ready(stats)
    t0 = time.perf_counter()
    steps = 0
    for _ in range(episodes):
        carry, stats = fn(carry)
        steps += int(stats.length)
    return steps / (time.perf_counter() - t0)


def paper_preset_steps_per_second(agent: str, episodes: int = 150) -> float:
    """Steps per second of real training with the paper's preset through the runner (success check after
    every episode, true Q0 every 10th, progress files): its episodes are short while the agent sits in the
    local optimum, so the per-episode costs weigh most here."""
    import tempfile

    from invpend.agents.config import AgentConfig
    from invpend.runs.runner import train
    from invpend.training.config import TrainConfig

    cfg = TrainConfig(agent_config=AgentConfig.for_agent(agent), max_episodes=episodes, stop="none",
                      checkpoint_every=episodes)
    marks = []
    train(cfg, tempfile.mkdtemp(), callback=lambda row: marks.append((time.perf_counter(), row["steps"])))
    (t0, s0), (t1, s1) = marks[0], marks[-1]  # from the end of the first episode: compilation excluded
    return (s1 - s0) / (t1 - t0)


def sbx_steps_per_second(algorithm: str, steps: int) -> float:
    import sbx

    from invpend.envs.gym_env import CartPoleSwingUpEnv
    from invpend.rig.params import PlantParams

    env = CartPoleSwingUpEnv(params=PlantParams(track_limit=1e9))
    model = getattr(sbx, algorithm)("MlpPolicy", env, learning_starts=128, batch_size=128, train_freq=1,
                                    gradient_steps=1, policy_kwargs={"net_arch": [128, 200]}, seed=0, verbose=0)
    model.learn(total_timesteps=256)  # compile
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def _rate_in_process(agent: str, src: str | None) -> float:
    """``agent``'s episode rate measured in a fresh process, on the invpend in ``src`` (None: this one)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=src) if src else os.environ
    out = subprocess.run([sys.executable, __file__, "--rate", agent], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.split()[-1])


def against(commit: str, agents=("ddpg", "improved-ddpg"), rounds: int = 3) -> list[tuple[str, float, float]]:
    """(agent, our best rate, the commit's best rate), measured alternately in separate processes."""
    import subprocess
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    tree = Path(tempfile.mkdtemp()) / "ref"
    subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", str(tree), commit], check=True,
                   capture_output=True)
    try:
        rows = []
        for agent in agents:
            ours, theirs = [], []
            for _ in range(rounds):
                ours.append(_rate_in_process(agent, str(root / "src")))
                theirs.append(_rate_in_process(agent, str(tree / "src")))
            rows.append((agent, max(ours), max(theirs)))
        return rows
    finally:
        subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tree)], capture_output=True)


def sb3_steps_per_second(steps: int) -> float:
    import torch
    from stable_baselines3 import TD3

    from invpend.envs.gym_env import CartPoleSwingUpEnv
    from invpend.rig.params import PlantParams

    torch.set_num_threads(1)
    env = CartPoleSwingUpEnv(params=PlantParams(track_limit=1e9))
    model = TD3("MlpPolicy", env, learning_starts=128, batch_size=128, train_freq=1, gradient_steps=1,
                policy_kwargs={"net_arch": [128, 200]}, seed=0, verbose=0)
    model.learn(total_timesteps=256)  # warm up
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def main():
    ap = harness.parser(__doc__)
    ap.add_argument("--steps", type=int, default=2500, help="SB3 and SBX steps to time")
    ap.add_argument("--against", metavar="COMMIT", help="also measure this commit's trainer (DDPG, improved DDPG)")
    ap.add_argument("--losses", action="store_true", help="only the cost of logging the losses, per agent")
    ap.add_argument("--rate", help=argparse.SUPPRESS)  # one agent's episode rate, for --against's processes
    args = ap.parse_args()
    if args.rate:
        print(invpend_steps_per_second(args.rate))
        return
    if args.losses:
        print(harness.head("agent", "losses logged, steps/s:", "not logged, steps/s:", "ratio:"))
        for agent, logged, plain in losses_cost():
            print(f"| {agent} | {logged:,.0f} | {plain:,.0f} | {logged / plain:.3f} |")
        return
    if args.against:
        print(harness.head("agent", "this tree, steps/s:", f"{args.against}, steps/s:", "ratio:"))
        for agent, ours, theirs in against(args.against):
            print(f"| {agent} | {ours:,.0f} | {theirs:,.0f} | {ours / theirs:.3f} |")
    rows = [(f"invpend {a}", invpend_steps_per_second(a)) for a in ("ddpg", "improved-ddpg", "td3", "sac")]
    rows += [(f"invpend {a}, paper preset through the runner", paper_preset_steps_per_second(a))
             for a in ("ddpg", "improved-ddpg")]
    try:
        rows += [(f"SBX {a}", sbx_steps_per_second(a, args.steps)) for a in ("TD3", "SAC")]
        rows.append(("SB3 TD3", sb3_steps_per_second(args.steps)))
    except ImportError:
        print("(Stable-Baselines3 or SBX not installed: pip install -e '.[compare]')")
    base = rows[-1][1] if rows[-1][0] == "SB3 TD3" else None
    print(harness.head("trainer", "env steps/s (1 update each):", "ratio to SB3 TD3:"))
    for name, sps in rows:
        print(f"| {name} | {sps:,.0f} | {sps / base:.2f}x |" if base else f"| {name} | {sps:,.0f} | — |")


if __name__ == "__main__":
    main()
