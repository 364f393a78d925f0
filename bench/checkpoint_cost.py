"""What checkpointing every episode would cost: the share of a run's wall time spent writing its checkpoint and
policies, measured inside one run that saves after every episode (so both sides share the machine's noise).

A kill repeats the episodes since the last checkpoint (``checkpoint_every``, default 10); checkpointing every
episode would repeat none. This measures what that would cost, per preset:

    python bench/checkpoint_cost.py [--episodes 30] [--presets fast paper]

For each preset it prints the time per episode, the time per save (``checkpoint.npz`` plus the policy files),
the share of the run the saves took at ``checkpoint_every=1`` and what it would be at the default 10, and the
checkpoint's size at the end (the replay pool grows with the run, and the pool is most of the file).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import harness

from invpend.host.xla import single_threaded

single_threaded()  # before JAX is imported


def measure(preset: str, episodes: int) -> dict:
    from invpend.runs import keeping, runner
    from invpend.runs.config_file import resolve

    cfg = resolve("improved-ddpg", preset, max_episodes=episodes, checkpoint_every=1, stop="none", seed=0)
    spent = []
    save = keeping.KeptPolicies.save

    def timed(self, carry, config_text):
        t = time.perf_counter()
        save(self, carry, config_text)
        spent.append(time.perf_counter() - t)

    keeping.KeptPolicies.save = timed
    try:
        with tempfile.TemporaryDirectory() as folder:
            result = runner.train(cfg, Path(folder) / "run")
            size = (Path(folder) / "run" / "checkpoint.npz").stat().st_size
    finally:
        keeping.KeptPolicies.save = save
    rows = result.rows
    # the first episode's wall time holds the compilation; the share is of the episodes after it
    run_s = rows[-1]["wall_s"] - rows[0]["wall_s"]
    saves_s = sum(spent[1:])
    per_episode = run_s / (len(rows) - 1)
    per_save = saves_s / (len(spent) - 1)
    return {"preset": preset, "episodes": len(rows), "episode_s": per_episode, "save_s": per_save,
            "share_every_1": saves_s / run_s, "share_every_10": per_save / (10 * per_episode),
            "checkpoint_mb": size / 1e6}


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--presets", nargs="+", default=["fast", "paper"])
    args = parser.parse_args()
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"checkpointing every episode ({args.episodes} episodes, improved DDPG, seed 0)")
    for col in ("preset", "s per episode", "s per save", "share of the run, every episode",
                "share, every 10 (default)", "checkpoint MB at the end"):
        table.add_column(col)
    for preset in args.presets:
        m = measure(preset, args.episodes)
        table.add_row(preset, f"{m['episode_s']:.3f}", f"{m['save_s']:.3f}", f"{m['share_every_1']:.1%}",
                      f"{m['share_every_10']:.1%}", f"{m['checkpoint_mb']:.1f}")
    Console(width=160).print(table)


if __name__ == "__main__":
    main()
