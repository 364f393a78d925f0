"""Closed-loop rollouts per second: the batched robustness evaluation (all grid points in one compiled,
vmapped call) against a loop over the same grid calling the numpy policy and one plant at a time
(``invpend.evaluation.simulate``), side by side in one run. Goal: at least 20x.

    python bench/robustness.py [--points 256] [--loop-points 8] [--policy DIR]

Without ``--policy`` an untrained actor of the paper's size is used: the cost does not depend on the weights.
"""

from __future__ import annotations

import tempfile
import time

from invpend.host.xla import single_threaded

single_threaded()  # one core for each side, before JAX is imported

import harness  # noqa: E402
import jax  # noqa: E402
import numpy as np  # noqa: E402

from invpend.agents.config import AgentConfig  # noqa: E402
from invpend.controllers.policy import load_policy, save_policy  # noqa: E402
from invpend.envs.task import initial_state  # noqa: E402
from invpend.evaluation.robustness import batched_closed_loop, grid_points, parse_axis  # noqa: E402
from invpend.evaluation.simulate import simulate  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402
from invpend.training.config import TrainConfig  # noqa: E402
from invpend.training.episode import init_carry  # noqa: E402


def main():
    ap = harness.parser(__doc__)
    ap.add_argument("--points", type=int, default=256, help="grid points of the batched side (a square grid)")
    ap.add_argument("--loop-points", type=int, default=8, help="grid points the loop runs (its rate is per rollout)")
    ap.add_argument("--policy", help="a run folder with a trained policy")
    args = ap.parse_args()
    if args.policy:
        policy = load_policy(args.policy)
    else:
        folder = tempfile.mkdtemp()
        cfg = TrainConfig(agent_config=AgentConfig.for_agent("ddpg"))
        save_policy(folder, "ddpg", 15.0, jax.device_get(init_carry(cfg).agent.actor))
        policy = load_policy(folder)
    side = int(round(args.points ** 0.5))
    points = grid_points([parse_axis(f"pole_mass=0.5x:2x:{side}"), parse_axis(f"cart_friction=0:6x:{side}")])
    steps, start = 500, initial_state("hanging")
    dist = np.zeros(steps)
    t0 = time.perf_counter()
    batched_closed_loop(policy, points, dist, start)  # the first call compiles for this batch
    first = len(points) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    batched_closed_loop(policy, points, dist, start)
    batched = len(points) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for p in points[:args.loop_points]:
        simulate(policy, PlantParams().replace(**p), None, start, steps * 0.02)
    loop = args.loop_points / (time.perf_counter() - t0)
    print(f"10 s closed loops of a {len(policy.weights)}-layer policy, {len(points)} grid points\n")
    print(harness.head("evaluation", "rollouts/s:", "ratio:"))
    print(f"| batched (one vmapped, compiled call) | {batched:.1f} | {batched / loop:.0f}x |")
    print(f"| batched, first call (compile included) | {first:.1f} | {first / loop:.0f}x |")
    print(f"| loop: numpy policy, one plant at a time | {loop:.2f} | 1x |")


if __name__ == "__main__":
    main()
