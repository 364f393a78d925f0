"""Episodes to solve (the first behavioural success, :func:`invpend.envs.task.behavioural_success`), invpend's agents,
each preset, over several seeds: median, range and wall time; optionally beside peers from other libraries:
Stable-Baselines3's DDPG and TD3 (with the paper's settings) and SBX's (Stable-Baselines-JAX) SAC and CrossQ (with
their defaults), each checked for behavioural success after every training episode.

    python bench/episodes_to_solve.py [--seeds 5] [--max-episodes 200] [--agents ddpg,improved-ddpg,td3,sac]
    python bench/episodes_to_solve.py --skip-invpend --sb3 --sb3-algos sbx-sac,sbx-crossq --initial anywhere
        # the peers as the fast preset trains: episodes start at rest at a random angle (needs 'compare')
    python bench/episodes_to_solve.py --skip-invpend --sb3 --sb3-algos sbx-sac --initial anywhere --track-guard
        # ... and as the efficient preset trains: the track's ends guarded (invpend.envs.gym_env.TrackGuard)

The faithful comparison of the README (an hour or more on 2 cores; run the two side by side):

    python bench/episodes_to_solve.py --presets paper --seeds 10 --max-episodes 1000 --out bench-runs/faithful
    python bench/episodes_to_solve.py --skip-invpend --sb3 --sb3-seeds 5 --sb3-max-steps 100000 \
        --out bench-runs/faithful

A seed that never succeeds counts as "not solved" (listed, and kept out of the median). Runs are
kept in --out and reused when the script runs again.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from invpend.host.xla import single_threaded  # noqa: E402  (light: no JAX yet)

single_threaded()  # before JAX is imported

import harness  # noqa: E402
import numpy as np  # noqa: E402


def summarise(name, episodes, walls, paper_first):
    solved = [e for e in episodes if e is not None]
    med = f"{np.median(solved):.0f}" if solved else "—"
    rng = f"{min(solved)}–{max(solved)}" if solved else "—"
    wall = [w for e, w in zip(episodes, walls, strict=False) if e is not None]
    wall_txt = f"{np.median(wall):.0f} (max {max(wall):.0f})" if wall else "—"
    paper = ", ".join("—" if p is None else str(p) for p in paper_first)
    return (f"| {name} | {len(solved)}/{len(episodes)} | {med} | {rng} | {wall_txt} | {paper} |")


def invpend_runs(agent, preset, seeds, max_episodes, out):
    from invpend.agents.config import AgentConfig
    from invpend.runs.pool import train_seeds
    from invpend.runs.progress import read_progress
    from invpend.training.config import TrainConfig
    from invpend.training.presets import apply_preset

    cfg = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent(agent),
                                   max_episodes=max_episodes, checkpoint_every=50), preset)
    folder = out / f"{agent}-{preset}"
    resume = folder.exists()
    results = train_seeds(cfg, seeds, folder, resume=resume)
    episodes = [results[s].first_success for s in seeds]
    walls = []
    for s in seeds:
        rows = read_progress(folder / f"seed-{s}" / "progress.csv")
        e = results[s].first_success
        walls.append(rows[e - 1]["wall_s"] if e else rows[-1]["wall_s"])
    paper = [results[s].first_paper_cumulative for s in seeds]
    return episodes, walls, paper


def peer_model(algo, env, seed):
    """SB3's DDPG or TD3 with the paper's networks and settings ('ddpg', 'td3'), or SBX's SAC or CrossQ with
    their defaults ('sbx-sac', 'sbx-crossq')."""
    if algo.startswith("sbx-"):
        import sbx

        cls = {"sbx-sac": sbx.SAC, "sbx-crossq": sbx.CrossQ}[algo]
        return cls("MlpPolicy", env, seed=seed, verbose=0)
    import torch
    from stable_baselines3 import DDPG, TD3
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    from invpend.agents.config import AgentConfig
    from invpend.rig.params import CONTROL_PERIOD

    torch.set_num_threads(1)
    ac = AgentConfig.for_agent("ddpg")  # the paper's settings
    noise = OrnsteinUhlenbeckActionNoise(np.zeros(1), np.full(1, ac.ou_sigma / env.params.force_limit),
                                         theta=ac.ou_theta, dt=CONTROL_PERIOD)
    cls = DDPG if algo == "ddpg" else TD3
    return cls("MlpPolicy", env, learning_rate=ac.critic_lr, buffer_size=ac.replay_capacity,
               learning_starts=ac.learning_starts, batch_size=ac.minibatch, tau=ac.tau, gamma=ac.discount,
               train_freq=1, gradient_steps=1, action_noise=noise, policy_kwargs={"net_arch": list(ac.hidden)},
               seed=seed, verbose=0)


def sb3_run(algo, seed, max_steps, initial="hanging", track_guard=False):
    """Train a peer (:func:`peer_model`) on episodes that start at ``initial`` (with ``track_guard``, the track's
    ends guarded in them), checking behavioural success (from hanging, unguarded) after each episode: (episodes
    to success or None, wall s, steps)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from invpend.envs.gym_env import CartPoleSwingUpEnv, TrackGuard
    from invpend.envs.task import BALANCE_ANGLE, SUCCESS_WITHIN, wrap_angle
    from invpend.rig.params import CONTROL_PERIOD

    env = CartPoleSwingUpEnv(initial=initial)
    model = peer_model(algo, env, seed)

    check_env = CartPoleSwingUpEnv()

    def behavioural_success() -> bool:
        """invpend.envs.task.behavioural_success, stopped as soon as its outcome is known (off the track, or
        unbalanced after 5 s), so that a policy caught in the local optimum costs a few dozen steps."""
        obs, _ = check_env.reset(seed=0)
        within = round(SUCCESS_WITHIN / CONTROL_PERIOD)
        for k in range(1, check_env.max_episode_steps + 1):
            obs, _, terminated, _, info = check_env.step(model.predict(obs, deterministic=True)[0])
            theta = abs(wrap_angle(info["state"][2]))
            if terminated or (k >= within and theta >= BALANCE_ANGLE):
                return False
        return True

    class Check(BaseCallback):
        def __init__(self):
            super().__init__()
            self.episodes, self.first, self.rewards, self.paper = 0, None, [], None
            self.t0 = time.perf_counter()

        def _on_step(self):
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=False):
                if not done:
                    continue
                self.episodes += 1
                self.rewards.append(info["episode"]["r"] if "episode" in info else np.nan)
                if behavioural_success():
                    self.first = self.episodes
                    self.wall = time.perf_counter() - self.t0
                    return False
            return True

    from stable_baselines3.common.monitor import Monitor

    model.set_env(Monitor(TrackGuard(env) if track_guard else env))
    check = Check()
    model.learn(total_timesteps=max_steps, callback=check)
    return check.first, getattr(check, "wall", time.perf_counter() - check.t0), model.num_timesteps


def main():
    ap = harness.parser(__doc__)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--max-episodes", type=int, default=200)
    ap.add_argument("--presets", default="paper,fast")
    ap.add_argument("--agents", default="ddpg,improved-ddpg")
    ap.add_argument("--out", default="bench-runs")
    ap.add_argument("--sb3", action="store_true", help="also the peers of --sb3-algos")
    ap.add_argument("--sb3-seeds", type=int, default=3)
    ap.add_argument("--sb3-max-steps", type=int, default=60_000)
    ap.add_argument("--sb3-algos", default="ddpg,td3", help="of ddpg, td3 (SB3), sbx-sac, sbx-crossq (SBX)")
    ap.add_argument("--initial", default="hanging", help="where the peers' training episodes start (the fast "
                    "preset's: anywhere)")
    ap.add_argument("--track-guard", action="store_true", help="guard the track's ends in the peers' training "
                    "episodes (the efficient preset's)")
    ap.add_argument("--sb3-first-seed", type=int, default=0, help="the peers' seeds start here")
    ap.add_argument("--skip-invpend", action="store_true", help="only the SB3 runs")
    args = ap.parse_args()
    out = Path(args.out)
    seeds = list(range(args.seeds))
    lines = []
    record = {}
    for preset in ([] if args.skip_invpend else args.presets.split(",")):
        for agent in args.agents.split(","):
            t0 = time.perf_counter()
            episodes, walls, paper = invpend_runs(agent, preset, seeds, args.max_episodes, out)
            record[f"{agent}-{preset}"] = {"episodes": episodes, "wall_s": walls, "paper_first": paper,
                                           "bench_wall_s": time.perf_counter() - t0}
            lines.append(summarise(f"invpend {agent}, preset {preset}", episodes, walls, paper))
    guarded, slug = (", track guarded", "-guarded") if args.track_guard else ("", "")
    if args.sb3:
        for algo in args.sb3_algos.split(","):
            res = [sb3_run(algo, s, args.sb3_max_steps, args.initial, args.track_guard)
                   for s in range(args.sb3_first_seed, args.sb3_first_seed + args.sb3_seeds)]
            record[f"{algo}-{args.initial}{slug}"] = {"episodes": [r[0] for r in res], "wall_s": [r[1] for r in res],
                                                "steps": [r[2] for r in res]}
            settings = "defaults" if algo.startswith("sbx-") else "paper's settings"
            lines.append(summarise(f"{algo} ({settings}, from {args.initial}{guarded}, ≤{args.sb3_max_steps:,} steps)",
                                   [r[0] for r in res], [r[1] for r in res], ["n/a"] * len(res)))
    print(f"episodes to behavioural success, {args.seeds} seeds, at most {args.max_episodes} episodes\n")
    print(harness.head("agent", "solved:", "median episodes:", "range:", "wall s to solve, median:",
                       "paper criterion (cumulative average) first met, per seed"))
    for line in lines:
        print(line)
    out.mkdir(parents=True, exist_ok=True)
    first = f"-from-seed-{args.sb3_first_seed}" if args.sb3_first_seed else ""
    sb3_name = f"episodes_to_solve-peers-{args.sb3_algos.replace(',', '-')}-{args.initial}{slug}{first}.json"
    name = "episodes_to_solve.json" if not args.skip_invpend else sb3_name
    (out / name).write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
