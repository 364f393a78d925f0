"""From an unknown rig to an agent that holds it: the way of ``bench/own_rig.py`` with a learnt controller at its end.
A rig of ``tests/test_identify.py`` (default: the heavy cart on a rail of 0.8 m) is excited and logged for 2 x 10 s in
an engine, identified, written as a rig file, and an agent is trained on it with ``invpend train --rig RIG.toml
--preset efficient``; each seed's kept policy then runs 30 s from hanging on the true rig, in invpend and in MuJoCo.

    python bench/own_rig_agent.py [--rig heavy-cart] [--engine mujoco] [--agent improved-ddpg] [--seeds 0,1,2,3]
                                  [--max-episodes 300] [--out DIR]

The policy sees what the rig file says the rig gives (its encoders; the velocities estimated from them), as a
controller on the rig would. Wall times are of this machine, the seeds trained in parallel.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from own_rig import identified  # noqa: E402
from short_rail import first_success  # noqa: E402
from test_identify import RIGS, _holds  # noqa: E402  (own_rig puts the tests on the path)

from invpend.controllers.registry import make_controller  # noqa: E402
from invpend.identify.report import rig_file  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402
from invpend.rig.rigfile import write_rig  # noqa: E402

FACT_NAMES = ("track_limit", "theta_counts", "x_resolution")
"""What the user gives with ``--set``: the rail and the encoders."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default="heavy-cart", choices=list(RIGS))
    parser.add_argument("--engine", default="mujoco", choices=("invpend", "mujoco"),
                        help="the engine that plays the rig for its logs")
    parser.add_argument("--agent", default="improved-ddpg")
    parser.add_argument("--seeds", default="0,1,2,3")
    parser.add_argument("--max-episodes", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("own-rig-agent"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    true = PlantParams(**RIGS[args.rig])
    start = time.perf_counter()
    fit, seconds, _ = identified(true, args.engine)
    rig_path = args.out / "rig.toml"
    write_rig(rig_path, rig_file(fit, f"{args.rig} in {args.engine}, 2 x 10 s", FACT_NAMES))
    fitted_at = time.perf_counter() - start
    train_dir = args.out / args.agent
    subprocess.run([sys.executable, "-m", "invpend", "train", "--agent", args.agent, "--preset", "efficient",
                    "--rig", str(rig_path), "--seeds", args.seeds, "--max-episodes", str(args.max_episodes),
                    "--out", str(train_dir), "--json"], check=True, capture_output=True)
    trained_at = time.perf_counter() - start
    errors = ", ".join(f"{k} {100 * (fit.values[k] / getattr(true, k) - 1):+.1f} %"
                       for k in ("cart_mass", "pole_mass", "pole_half_length"))
    print(f"rig {args.rig}, logs from {args.engine}: {seconds:g} s of data, fit {errors}; fitted in {fitted_at:.0f} s, "
          f"trained ({args.agent}, efficient, at most {args.max_episodes} episodes, seeds {args.seeds}) "
          f"{trained_at:.0f} s after the logs")
    print()
    print("| seed | first success (episode) | held 30 s, invpend | held 30 s, MuJoCo | reach / rail (invpend, "
          "MuJoCo) |")
    print("| ---: | ---: | --- | --- | --- |")
    rows = []
    for seed in args.seeds.split(","):
        seed_dir = train_dir / f"seed-{seed}"
        first = first_success(seed_dir)
        policy = make_controller(f"policy:{seed_dir}", fit.plant)
        checks = [_holds(policy, true, engine) for engine in ("invpend", "mujoco")]
        held = [ok and reach <= true.track_limit for ok, reach in checks]
        rows.append({"seed": int(seed), "first_success": first, "held": held,
                     "reach": [reach / true.track_limit for _, reach in checks]})
        print(f"| {seed} | {first if first is not None else f'>{args.max_episodes}'} | "
              + " | ".join("yes" if h else "no" for h in held) + " | "
              + ", ".join(f"{r:.2f}" for r in rows[-1]["reach"]) + " |", flush=True)
    (args.out / "results.json").write_text(json.dumps({"rig": args.rig, "engine": args.engine, "seconds": seconds,
                                                       "fitted_s": fitted_at, "trained_s": trained_at,
                                                       "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
