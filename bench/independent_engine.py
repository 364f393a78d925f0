"""invpend's plant against MuJoCo, an engine that is not this project's (needs the 'compare' extra).

1. Open loop: 2 s of random forces from hanging; the largest deviation of the state, invpend's RK4 against
   MuJoCo's, for the nominal plant and single effects.
2. Closed loop: each controller from its usual start under the pulse train, on the plant with each effect of
   a real rig alone and with all of them together; held (behavioural success) and the settled max |theta| in
   each engine. MuJoCo's dry friction is its own (a constraint with stiction), not invpend's smooth sign.

    python bench/independent_engine.py [--controller lqr --controller policy:DIR ...] [--rig actuator_lag=0.05 ...]
"""

from __future__ import annotations

import math

import harness
import numpy as np

from invpend.controllers.registry import make_controller
from invpend.envs.task import behavioural_success, initial_state
from invpend.evaluation import mujoco_engine
from invpend.evaluation.metrics import metrics
from invpend.evaluation.robustness import default_start
from invpend.evaluation.simulate import simulate
from invpend.rig import scalar
from invpend.rig.disturbances import scenario
from invpend.rig.params import PlantParams

RIG = {"actuator_lag": 0.03, "coulomb_friction": 0.5, "force_deadband": 0.5, "theta_counts": 2048,
       "x_resolution": 5e-5, "pivot_friction": 0.002}
"""The rig of the closed-loop check (``--rig NAME=VALUE`` changes one effect)."""


def effects(rig: dict) -> dict:
    """Each effect alone, then all together."""
    return {"none": {}, **{f"{k}={v:g}": {k: v} for k, v in rig.items()}, "all together": rig}


def open_loop(kw: dict, substeps: int = 40, timestep: float = 1e-4) -> float:
    p = PlantParams(**kw, substeps=substeps)
    forces = np.random.default_rng(0).uniform(-p.force_limit, p.force_limit, 100)
    s0 = [0.0, 0.0, math.pi - 0.3, 0.0]
    engine = mujoco_engine.MujocoCartPole(p, timestep)
    engine.reset(s0)
    c, s, motor, worst = scalar.constants(p), np.array(s0), 0.0, 0.0
    for f in forces:
        motor, force = scalar.actuate(motor, f, c)
        s, _ = scalar.step(s, force, 0.0, c, p.substeps)
        worst = max(worst, float(np.max(np.abs(s - engine.step(f)))))
    return worst


def closed_loop(controller: str, kw: dict) -> tuple:
    p = PlantParams(**kw)
    start = initial_state(default_start(controller))
    out = []
    for run in (simulate, mujoco_engine.simulate):
        traj = run(make_controller(controller), p, scenario("pulse"), start, 10.0)
        out += [bool(behavioural_success(traj.states)), metrics(traj)["settled_max_abs_theta"]]
    return tuple(out)


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--controller", action="append", help="as in invpend simulate (default: lqr, energy-lqr)")
    ap.add_argument("--rig", action="append", default=[], metavar="NAME=VALUE",
                    help=f"one effect of the rig (default {', '.join(f'{k}={v:g}' for k, v in RIG.items())})")
    args = ap.parse_args()
    rig = dict(RIG)
    for item in args.rig:
        name, _, value = item.partition("=")
        if name not in RIG:
            ap.error(f"--rig {item}: choose from {', '.join(RIG)}")
        rig[name] = float(value)
    print(harness.head("open loop, 2 s of random forces", "max state deviation:"))
    for name, kw in {"nominal": {}, "point-mass pole": {"pole_inertia": "point"},
                     "frictions": {"cart_friction": 0.3, "pivot_friction": 0.005},
                     "actuator lag 30 ms": {"actuator_lag": 0.03}}.items():
        print(f"| {name} | {open_loop(kw):.2e} |")
    print("\n" + harness.head("controller", "effect", "held: invpend", "held: MuJoCo",
                              "settled max abs theta: invpend:", "MuJoCo:"))
    controllers = args.controller or ["lqr", "energy-lqr"]
    held = {}
    for controller in controllers:
        for name, kw in effects(rig).items():
            ours, ours_theta, theirs, theirs_theta = closed_loop(controller, kw)
            print(f"| {controller} | {name} | {ours} | {theirs} | {ours_theta:.4f} | {theirs_theta:.4f} |")
            held[controller, name] = (ours, theirs)
    print("\n" + harness.head("controller", "effects alone held in both engines:", "all together: invpend",
                              "MuJoCo"))
    alone = [n for n in effects(rig) if n not in ("none", "all together")]
    for controller in controllers:
        both = sum(all(held[controller, n]) for n in alone)
        print(f"| {controller} | {both} of {len(alone)} | {held[controller, 'all together'][0]} | "
              f"{held[controller, 'all together'][1]} |")
    n = sum(all(held[c, "all together"]) for c in controllers)
    print(f"\nall effects together ({', '.join(f'{k}={v:g}' for k, v in rig.items())}): held in both engines by "
          f"{n} of {len(controllers)} controllers")


if __name__ == "__main__":
    main()
