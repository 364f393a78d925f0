"""How often the rail-aware swing-up holds rigs it was not tuned on: rigs drawn from the ranges of real rigs (issue 31:
carts of 0.35 to 0.8 kg, poles of 0.08 to 0.3 kg and 0.18 to 0.45 m, rails of 0.8 to 1.5 m, every one with a dead zone,
a lagging actuator, dry and viscous friction, hinge friction and encoders), the design made on a model of each that is
off by a few per cent (as a fit from 20 s is), then 30 s from hanging on the true rig, in invpend and in MuJoCo.

    python bench/rail_designs.py [--rigs 12] [--seed 0] [--starts 5] [--engines invpend mujoco]
                                 [--rest-energy 0.98 0.995]

This measures the design alone, apart from the identification (``bench/own_rig.py`` runs both), on more rigs than the
tests hold. ``--starts N`` runs each rig from N starts, the pole hanging at rest 0 to 0.04 rad off (the switching law's
outcome on a rig turns on small differences: one start says little of how often it holds), and ``--rest-energy``
compares values of :data:`invpend.controllers.lqr.REST_ENERGY` side by side on the same rigs.
"""

from __future__ import annotations

import harness
import numpy as np

import invpend.controllers.lqr as lqr
from invpend.envs.task import initial_state
from invpend.errors import InvalidValue
from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import simulate
from invpend.rig.params import PlantParams

RANGES = {"cart_mass": (0.35, 0.8), "pole_mass": (0.08, 0.3), "pole_half_length": (0.18, 0.45),
          "track_limit": (0.4, 0.75), "cart_friction": (0.3, 3.0), "coulomb_friction": (0.1, 0.5),
          "pivot_friction": (0.0005, 0.002), "actuator_lag": (0.01, 0.03), "force_deadband": (0.2, 0.6)}
ENCODERS = ({"theta_counts": 2048.0, "x_resolution": 5e-5}, {"theta_counts": 4096.0, "x_resolution": 2e-5})
MODEL_ERROR = 0.03
"""How far each mass and the length of the model a design is made on may be from the rig's (drawn, uniform): the
fits of ``bench/own_rig.py`` come within 1 % but one (4 %)."""


def drawn_rigs(n: int, seed: int) -> list[tuple[PlantParams, PlantParams]]:
    """``n`` (true rig, model) pairs."""
    rng = np.random.default_rng(seed)
    pairs = []
    for i in range(n):
        values = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in RANGES.items()}
        true = PlantParams(**values, **ENCODERS[i % 2])
        model = true.replace(**{k: getattr(true, k) * (1 + rng.uniform(-MODEL_ERROR, MODEL_ERROR))
                                for k in ("cart_mass", "pole_mass", "pole_half_length")})
        pairs.append((true, model))
    return pairs


def holds(controller: lqr.RailSwingUp, true: PlantParams, engine: str, offset: float = 0.0) -> tuple[bool, float]:
    start = np.asarray(initial_state("hanging")) + np.array([0.0, 0.0, offset, 0.0])
    if engine == "mujoco":
        from invpend.evaluation.mujoco_engine import simulate as simulate_mujoco

        traj = simulate_mujoco(controller, true, start=tuple(start), duration=30.0)
    else:
        traj = simulate(controller, true, initial_state=start, duration=30.0)
    m = metrics(traj)
    return bool(m.balanced) and m.run_max_abs_x <= true.track_limit, float(m.swing_up_time)


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--rigs", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rest-energy", type=float, nargs="+", default=[lqr.REST_ENERGY])
    ap.add_argument("--starts", type=int, default=1, help="starts per rig, 0 to 0.04 rad off hanging")
    ap.add_argument("--engines", nargs="+", default=["invpend", "mujoco"])
    args = ap.parse_args()
    pairs = drawn_rigs(args.rigs, args.seed)
    offsets = np.linspace(-0.04, 0.04, args.starts) if args.starts > 1 else np.zeros(1)
    held = {(r, e): 0 for r in args.rest_energy for e in args.engines}
    ups: dict = {key: [] for key in held}
    designed = dict.fromkeys(args.rest_energy, 0)
    print(harness.head("rig:", "M:", "m:", "l:", "rail:",
                       *(f"{r:g} {e}" for r in args.rest_energy for e in args.engines)))
    for i, (true, model) in enumerate(pairs):
        cells = []
        for rest in args.rest_energy:
            lqr.REST_ENERGY = rest
            lqr.design_for_rail.cache_clear()
            try:
                controller = lqr.RailSwingUp(model)
            except InvalidValue:
                cells += ["no design"] * len(args.engines)
                continue
            designed[rest] += 1
            for engine in args.engines:
                runs = [holds(controller, true, engine, offset) for offset in offsets]
                held[rest, engine] += sum(ok for ok, _ in runs)
                ups[rest, engine] += [up for ok, up in runs if ok]
                cells.append(", ".join(f"{up:.1f} s" if ok else "**no**" for ok, up in runs))
        print(f"| {i} | {true.cart_mass:.2f} | {true.pole_mass:.2f} | {true.pole_half_length:.2f} | "
              f"{2 * true.track_limit:.2f} | " + " | ".join(cells) + " |", flush=True)
    print()
    for (rest, engine), n in held.items():
        print(f"REST_ENERGY {rest:g}, {engine}: held {n} of {len(pairs) * len(offsets)} runs ({designed[rest]} of "
              f"{len(pairs)} rigs designed), median swing-up {np.median(ups[rest, engine]):.1f} s")


if __name__ == "__main__":
    main()
