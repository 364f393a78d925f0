"""What each lever of a sample-efficient recipe contributes: variants of the fast preset, each trained over
seeds to its first behavioural success, reported in episodes, environment steps and wall time to success
(median and IQM with 95 % bootstrap intervals; unsolved seeds counted at the budget).

    python bench/efficient_recipe.py --seeds 10 [--variants sac,sac-utd4-ln] [--out bench-runs/efficient]

Runs are kept in --out (one folder per variant and seed) and reused when the script runs again, so variants
can be added one at a time. Wall time is the run's own, from its start (compilation included), on one core.
"""

from __future__ import annotations

from pathlib import Path

import harness

from invpend.host.xla import single_threaded  # noqa: E402  (light: no JAX yet)

single_threaded()

VARIANTS = {
    # name: (agent, preset, AgentConfig overrides)
    "improved-ddpg": ("improved-ddpg", "fast", {}),
    "td3": ("td3", "fast", {}),
    "sac": ("sac", "fast", {}),
    "sac-utd4": ("sac", "fast", {"updates_per_step": 4}),
    "sac-utd4-ln": ("sac", "fast", {"updates_per_step": 4, "critic_layer_norm": True}),
    "sac-utd8-ln": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True}),
    "sac-utd16-ln": ("sac", "fast", {"updates_per_step": 16, "critic_layer_norm": True}),
    "sac-utd4-ln-mb256": ("sac", "fast", {"updates_per_step": 4, "critic_layer_norm": True, "minibatch": 256}),
    "improved-ddpg-utd4-ln": ("improved-ddpg", "fast", {"updates_per_step": 4, "critic_layer_norm": True}),
    "td3-utd4-ln": ("td3", "fast", {"updates_per_step": 4, "critic_layer_norm": True}),
    "sac-rs0": ("sac", "fast", {"random_steps": 0}),
    "sac-utd4-ln-rs0": ("sac", "fast", {"updates_per_step": 4, "critic_layer_norm": True, "random_steps": 0}),
    "sac-utd8-ln-rs0": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True, "random_steps": 0}),
    "improved-ddpg-utd4-ln-rs0": ("improved-ddpg", "fast", {"updates_per_step": 4, "critic_layer_norm": True,
                                                            "random_steps": 0}),
    "sac-utd4-ln-rs250": ("sac", "fast", {"updates_per_step": 4, "critic_layer_norm": True, "random_steps": 250}),
    "sac-utd8-ln-rs250": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True, "random_steps": 250}),
    "sac-n3": ("sac", "fast", {"n_step": 3}),
    "sac-utd8-ln-n3": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True, "n_step": 3}),
    "improved-ddpg-n3": ("improved-ddpg", "fast", {"n_step": 3}),
    "sac-utd8-ln-h64": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True, "hidden": (64, 64)}),
    "improved-ddpg-tv2": ("improved-ddpg", "fast", {"terminal_value": -1973.92}),
    "improved-ddpg-rs250": ("improved-ddpg", "fast", {"random_steps": 250}),
    "improved-ddpg-sigma01": ("improved-ddpg", "fast", {"gaussian_sigma": 0.1}),
    "improved-ddpg-ln": ("improved-ddpg", "fast", {"critic_layer_norm": True}),
    "improved-ddpg-g99": ("improved-ddpg", "fast", {"discount": 0.99, "terminal_value": -493.48}),
    "improved-ddpg-tau01": ("improved-ddpg", "fast", {"tau": 0.01}),
    "improved-ddpg-utd2": ("improved-ddpg", "fast", {"updates_per_step": 2}),
    "improved-ddpg-utd4": ("improved-ddpg", "fast", {"updates_per_step": 4}),
    "efficient": ("sac", "efficient", {}),
    # the track's ends guarded in training episodes (invpend.envs.guard)
    "sac-guard": ("sac", "fast", {}, {"track_guard": True}),
    "improved-ddpg-guard": ("improved-ddpg", "fast", {}, {"track_guard": True}),
    "sac-utd4-ln-guard": ("sac", "fast", {"updates_per_step": 4, "critic_layer_norm": True}, {"track_guard": True}),
    "improved-ddpg-utd2-guard": ("improved-ddpg", "fast", {"updates_per_step": 2}, {"track_guard": True}),
    "td3-guard": ("td3", "fast", {}, {"track_guard": True}),
    "td3-utd2-guard": ("td3", "fast", {"updates_per_step": 2}, {"track_guard": True}),
    # ... with hidden layers of 64 and 64: about a sixth of the arithmetic per update
    "sac-guard-h64": ("sac", "fast", {"hidden": (64, 64)}, {"track_guard": True}),
    "improved-ddpg-guard-h64": ("improved-ddpg", "fast", {"hidden": (64, 64)}, {"track_guard": True}),
    "td3-guard-h64": ("td3", "fast", {"hidden": (64, 64)}, {"track_guard": True}),
    "ddpg-guard-h64": ("ddpg", "fast", {"hidden": (64, 64)}, {"track_guard": True}),
    "td3-utd2-guard-h64": ("td3", "fast", {"updates_per_step": 2, "hidden": (64, 64)}, {"track_guard": True}),
    "sac-utd4-ln-guard-h64": ("sac", "fast", {"updates_per_step": 4, "critic_layer_norm": True, "hidden": (64, 64)},
                              {"track_guard": True}),
    # a learned model of the plant (invpend.agents.model): half of each minibatch imagined, one step deep
    "sac-model": ("sac", "fast", {"model_ensemble": 5, "model_hidden": (200, 200)}),
    "improved-ddpg-model": ("improved-ddpg", "fast", {"model_ensemble": 5, "model_hidden": (200, 200)}),
    "sac-utd8-ln-model": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True, "model_ensemble": 5}),
    # prior data: a classical controller acts during the warm-up (not the pure goal: it brings prior knowledge)
    "sac-utd8-ln-lqrwarm": ("sac", "fast", {"updates_per_step": 8, "critic_layer_norm": True},
                            {"warmup": "energy-lqr"}),
    "improved-ddpg-lqrwarm": ("improved-ddpg", "fast", {}, {"warmup": "energy-lqr"}),
    "improved-ddpg-lqrwarm-n1": ("improved-ddpg", "fast", {}, {"warmup": "energy-lqr", "warmup_noise": 1.0}),
}
"""The variants measured; each names its agent, the preset it starts from, what it changes in the agent's
configuration and, optionally, in the training's."""


def config(name: str, seed: int, budget: int):
    from invpend.runs.config_file import resolve

    agent, preset, overrides, *training = VARIANTS[name]
    cfg = resolve(agent, preset, max_episodes=budget, seed=seed)
    # every variant stops at its first success: the recipe is judged by episodes to success alone
    return cfg.replace(agent_config=cfg.agent_config.replace(**overrides), eval_every=0, patience=0,
                       **(training[0] if training else {}))


def main() -> None:
    ap = harness.parser(__doc__)
    harness.add_seeds(ap, 10)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--against", metavar="VARIANT",
                    help="also give P(each variant needs fewer episodes than this one); its seeds run too")
    ap.add_argument("--max-episodes", type=int, default=100)
    ap.add_argument("--workers", type=int, default=None)
    harness.add_out(ap, "bench-runs/efficient")
    args = ap.parse_args()
    from invpend.reproduction.stats import censored, interval, probability_of_improvement
    from invpend.runs.sweep import Job, run_sweep

    names = harness.names(args.variants)
    if args.against and args.against not in names:
        names.insert(0, args.against)
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant {unknown[0]!r}; choose from {', '.join(VARIANTS)}")
    jobs = [Job(n, (("variant", n),), s, config(n, s, args.max_episodes)) for n in names for s in harness.seeds(args)]
    sweep = run_sweep(jobs, Path(args.out), workers=args.workers, replace_mismatched=True)
    budget = args.max_episodes
    print(f"\n{args.seeds} seeds a variant, budget {budget} episodes (unsolved counted at the budget)\n")
    print(harness.head("variant", "solved", "episodes to success, per seed", "median [95% CI]", "IQM [95% CI]",
                       "steps, median", "wall s to success, median [95% CI]",
                       *([f"P(fewer than {args.against})"] if args.against else [])))

    def episodes(name):
        return [r["episodes_to_success"] for r in sorted((r for r in sweep.rows if r["cell"] == name),
                                                         key=lambda r: r["seed"])]

    for n in names:
        rows = [r for r in sweep.rows if r["cell"] == n]
        per_seed = episodes(n)
        steps = [r["steps_to_success"] for r in rows if r["steps_to_success"] is not None]
        walls = [r["wall_s_to_success"] for r in rows if r["wall_s_to_success"] is not None]
        e = censored(per_seed, budget)
        listed = " ".join(f">{budget}" if x is None else str(x) for x in per_seed)
        solved = sum(x is not None for x in per_seed)
        line = (f"| {n} | {solved}/{len(rows)} | {listed} | {harness.estimate(interval(e, 'median'))} | "
                f"{harness.estimate(interval(e, 'iqm'))} "
                f"| {interval(steps, 'median').value:.0f} | {harness.estimate(interval(walls, 'median'), '.0f')} |")
        if args.against:
            p = probability_of_improvement(e, censored(episodes(args.against), budget))
            line += " — |" if n == args.against else f" {harness.estimate(p, '.2f')} |"
        print(line)


if __name__ == "__main__":
    main()
