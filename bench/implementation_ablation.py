"""Why the faithful DDPG solves later than Stable-Baselines3's: each implementation difference switched to
SB3's choice on its own, on top of the faithful preset (MATLAB's semantics), episodes to behavioural
success over seeds. Runs through ``invpend.runs.sweep`` (local processes), so a re-run reuses finished runs.

    python bench/implementation_ablation.py [--seeds 5] [--max-episodes 1000] [--out bench-runs/faithful]

The faithful row shares its folder (``ddpg-paper``) with ``bench/episodes_to_solve.py``'s runs.
"""

from __future__ import annotations

import json
from pathlib import Path

from invpend.host.xla import single_threaded

single_threaded()  # before JAX is imported

import harness  # noqa: E402

from invpend.agents.config import AgentConfig  # noqa: E402
from invpend.reproduction.stats import censored, interval  # noqa: E402
from invpend.runs.sweep import Job, run_sweep  # noqa: E402
from invpend.training.config import TrainConfig  # noqa: E402
from invpend.training.presets import apply_preset  # noqa: E402

SB3_CRITIC = {"critic_action_input": "input", "critic_action": "normalised", "critic_action_bias": True}
SB3_ALL = {"actor_lr": 1e-3, "grad_clip_method": "none", "l2_regularisation": 0.0, "sigma_decay": 0.0, "init": "torch",
           **SB3_CRITIC}
ROWS = {
    "ddpg-paper": ("faithful (MATLAB's semantics)", {}),
    "sb3-actor-lr": ("actor learning rate 1e-3, as SB3's one rate", {"actor_lr": 1e-3}),
    "sb3-no-clip": ("no gradient threshold", {"grad_clip_method": "none"}),
    "sb3-no-l2": ("no L2 regularisation", {"l2_regularisation": 0.0}),
    "sb3-no-sigma-decay": ("OU sigma does not decay", {"sigma_decay": 0.0}),
    "sb3-critic": ("SB3's critic: action at the input, normalised, with bias", SB3_CRITIC),
    "sb3-init": ("PyTorch's initial weight range", {"init": "torch"}),
    "sb3-warmup": ("uniformly random actions for the first 128 steps, as SB3 before learning_starts",
                   {"random_steps": 128}),
    "sb3-all": ("all of SB3's choices above but the warm-up", SB3_ALL),
    "sb3-all-warmup": ("all of SB3's choices above", {**SB3_ALL, "random_steps": 128}),
}


def main():
    ap = harness.parser(__doc__)
    harness.add_seeds(ap, 5)
    ap.add_argument("--max-episodes", type=int, default=1000)
    harness.add_out(ap, "bench-runs/faithful")
    ap.add_argument("--rows", default=",".join(ROWS))
    args = ap.parse_args()
    jobs = []
    for cell in harness.names(args.rows):
        _, changes = ROWS[cell]
        # The same configuration as bench/episodes_to_solve.py's runs, so that its folders are reused.
        base = apply_preset(TrainConfig(agent_config=AgentConfig.for_agent("ddpg"),
                                        max_episodes=args.max_episodes, checkpoint_every=50), "paper")
        cfg = base.replace(agent_config=base.agent_config.replace(**changes))
        jobs += [Job(cell, tuple(changes.items()), s, cfg.replace(seed=s)) for s in harness.seeds(args)]
    def report(job, row):
        print(f"{job.cell} seed {job.seed}: {row.get('status')} at {row.get('episodes_to_success')}", flush=True)

    result = run_sweep(jobs, Path(args.out), on_done=report)
    print(f"\nDDPG, paper preset, {args.seeds} seeds, at most {args.max_episodes} episodes; IQM of episodes to "
          "success (unsolved counted at the budget) with its 95 % bootstrap interval\n")
    print(harness.head("change from the faithful DDPG", "solved:", "median:", "IQM [95 % CI]", "episodes per seed"))
    record = {}
    for cell in harness.names(args.rows):
        rows = [r for r in result.rows if r["cell"] == cell]
        eps = [r.get("episodes_to_success") for r in rows]
        est = interval(censored(eps, args.max_episodes), "iqm")
        med = interval(censored(eps, args.max_episodes), "median")
        solved = sum(e is not None for e in eps)
        per_seed = ", ".join("—" if e is None else str(e) for e in eps)
        print(harness.row(ROWS[cell][0], f"{solved}/{len(eps)}", f"{med.value:.0f}", harness.estimate(est, ".0f"),
                          per_seed))
        record[cell] = {"episodes": eps, "iqm": est._asdict(), "median": med.value}
    (Path(args.out) / "implementation_ablation.json").write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
