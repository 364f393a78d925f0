"""invpend's plant against MuJoCo, an engine that is not this project's (needs the 'compare' extra).

1. Open loop: 2 s of random forces from hanging; the largest deviation of the state, invpend's RK4 against
   MuJoCo's, for the nominal plant and single effects.
2. Closed loop: each controller from its usual start under the pulse train, on the plant with each effect of
   a real rig alone and with all of them together; held (behavioural success) and the settled max |theta| in
   each engine. MuJoCo's dry friction is its own (a constraint with stiction), not invpend's smooth sign.

    python bench/independent_engine.py [--controller lqr --controller energy-lqr --controller policy:DIR ...]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from invpend import mujoco_plant, plant_float
from invpend.controllers.registry import make_controller
from invpend.disturbances import scenario
from invpend.evaluation import metrics, simulate
from invpend.params import PlantParams
from invpend.robustness import default_start
from invpend.task import behavioural_success, initial_state

RIG = {"actuator_lag": 0.03, "coulomb_friction": 0.5, "force_deadband": 0.5, "theta_counts": 2048,
       "x_resolution": 5e-5, "pivot_friction": 0.002}
EFFECTS = {"none": {}, **{f"{k}={v:g}": {k: v} for k, v in RIG.items()}, "all together": RIG}


def open_loop(kw: dict, substeps: int = 40, timestep: float = 1e-4) -> float:
    p = PlantParams(**kw, substeps=substeps)
    forces = np.random.default_rng(0).uniform(-p.force_limit, p.force_limit, 100)
    s0 = [0.0, 0.0, math.pi - 0.3, 0.0]
    engine = mujoco_plant.MujocoCartPole(p, timestep)
    engine.reset(s0)
    c, s, motor, worst = plant_float.constants(p), np.array(s0), 0.0, 0.0
    for f in forces:
        motor, force = plant_float.actuate(motor, f, c)
        s, _ = plant_float.step(s, force, 0.0, c, p.substeps)
        worst = max(worst, float(np.max(np.abs(s - engine.step(f)))))
    return worst


def closed_loop(controller: str, kw: dict) -> tuple:
    p = PlantParams(**kw)
    start = initial_state(default_start(controller))
    out = []
    for run in (simulate, mujoco_plant.simulate):
        traj = run(make_controller(controller), p, scenario("pulse"), start, 10.0)
        out += [bool(behavioural_success(traj.states)), metrics(traj)["settled_max_abs_theta"]]
    return tuple(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", action="append", help="as in invpend simulate (default: lqr, energy-lqr)")
    args = ap.parse_args()
    print("| open loop, 2 s of random forces | max state deviation |\n| --- | ---: |")
    for name, kw in {"nominal": {}, "point-mass pole": {"pole_inertia": "point"},
                     "frictions": {"cart_friction": 0.3, "pivot_friction": 0.005},
                     "actuator lag 30 ms": {"actuator_lag": 0.03}}.items():
        print(f"| {name} | {open_loop(kw):.2e} |")
    print("\n| controller | effect | held: invpend | held: MuJoCo | settled max abs theta: invpend | MuJoCo |")
    print("| --- | --- | --- | --- | ---: | ---: |")
    for controller in args.controller or ["lqr", "energy-lqr"]:
        for name, kw in EFFECTS.items():
            ours, ours_theta, theirs, theirs_theta = closed_loop(controller, kw)
            print(f"| {controller} | {name} | {ours} | {theirs} | {ours_theta:.4f} | {theirs_theta:.4f} |")


if __name__ == "__main__":
    main()
