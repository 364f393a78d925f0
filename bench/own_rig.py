"""From an unknown rig to a controller that holds it: the seconds of rig data used, how close the fit comes, the wall
time from the logs to the designed controller, and whether it holds the rig, for the rigs of
``tests/identify/test_identify.py`` in invpend and in MuJoCo (an engine that is not this project's; its dry friction
sticks). 
    python bench/own_rig.py [--engines invpend mujoco] [--rigs heavy-cart long-pole light] [--drawn N --seed S]

Each rig goes through what the guide's "Your own rig" describes: a cautious 10 s signal designed on a guess (the
paper's plant on the rig's rail, with its encoders), the first fit, a stronger 10 s signal designed on it, the fit of
both logs, and the rail-aware energy swing-up designed on that fit (``energy-lqr``), run for 30 s from hanging on the
true rig. Wall times are of this machine, in one process, compilation included. ``--drawn N`` takes N rigs drawn from
the ranges of real rigs in ``bench/rail_designs.py`` (``drawn-S-I``: seed S, rig I) instead of the tests' three;
``--single`` fits one log of 20 s whose signal is designed on the guess alone (``invpend excite --duration 20`` with the
facts, then ``invpend identify``), the shortest way a user may take.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "identify"))

import harness  # noqa: E402
from test_identify import RIGS, _facts, _holds  # noqa: E402  (the tests' rigs, held out of the design)

from invpend.controllers.registry import make_controller  # noqa: E402
from invpend.errors import InvalidValue  # noqa: E402
from invpend.identify.excite import IDENTIFIED_VARIANTS, excitation, play, play_mujoco  # noqa: E402
from invpend.identify.fit import identify  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402


def identified(true: PlantParams, engine: str, single: bool = False) -> tuple:
    """(the fit of two 10 s logs of ``true`` played in ``engine``, or of one of 20 s designed on the guess
    (``single``), the seconds of log, the wall times so far)."""
    facts = _facts(true)
    record = play_mujoco if engine == "mujoco" else play
    clock = {"identify": 0.0, "design signal": 0.0}

    def timed(key, work, *args, **kwargs):
        t = time.perf_counter()
        out = work(*args, **kwargs)
        clock[key] += time.perf_counter() - t
        return out

    if single:
        log = record(timed("design signal", excitation, facts, 20.0), true)
        return timed("identify", identify, log, facts), log.seconds, clock
    first = record(timed("design signal", excitation, facts, 10.0), true)
    rough = timed("identify", identify, first, facts)
    second = record(timed("design signal", excitation, rough.plant, 10.0, seed=1, variants=IDENTIFIED_VARIANTS),
                    true)
    fit = timed("identify", identify, [first, second], facts, guess=rough.plant)
    return fit, first.seconds + second.seconds, clock


def run(name: str, true: PlantParams, engine: str, single: bool = False) -> dict:
    fit, seconds, clock = identified(true, engine, single)
    t = time.perf_counter()
    try:
        controller = make_controller("energy-lqr", fit.plant)
    except InvalidValue:  # no design keeps the fitted model on its rail
        controller = None
    clock["design controller"] = time.perf_counter() - t
    held, reach = _holds(controller, true, engine) if controller is not None else (False, float("nan"))
    held = held and reach <= true.track_limit
    errors = {k: 100 * (fit.values[k] / getattr(true, k) - 1) for k in ("cart_mass", "pole_mass", "pole_half_length")}
    return {"rig": name, "engine": engine, "seconds": seconds, **errors, **clock,
            "held": held, "reach": reach / true.track_limit,
            "identified": sum(fit.identified.values()), "fitted": len(fit.identified)}


def main() -> None:
    parser = harness.parser(__doc__)
    parser.add_argument("--engines", nargs="+", default=["invpend", "mujoco"])
    parser.add_argument("--rigs", nargs="+", default=list(RIGS))
    parser.add_argument("--drawn", type=int, default=0, help="rigs drawn from the ranges of real rigs instead")
    parser.add_argument("--seed", type=int, default=0, help="the draw's seed")
    parser.add_argument("--single", action="store_true",
                        help="one log of 20 s, its signal designed on the guess, instead of two of 10 s")
    args = parser.parse_args()
    if args.drawn:
        from rail_designs import drawn_rigs

        rigs = {f"drawn-{args.seed}-{i}": true for i, (true, _) in enumerate(drawn_rigs(args.drawn, args.seed))}
    else:
        rigs = {name: PlantParams(**RIGS[name]) for name in args.rigs}
    from rich.console import Console
    from rich.table import Table

    table = Table(title="from 20 s of an unknown rig to a controller")
    for col in ("rig", "engine", "s of data", "M err %", "m err %", "l err %", "identified", "identify s",
                "signals s", "controller s", "held 30 s", "max |x| / rail"):
        table.add_column(col)
    for engine in args.engines:
        for name, true in rigs.items():
            r = run(name, true, engine, args.single)
            table.add_row(r["rig"], r["engine"], f"{r['seconds']:g}", f"{r['cart_mass']:+.1f}",
                          f"{r['pole_mass']:+.1f}", f"{r['pole_half_length']:+.1f}",
                          f"{r['identified']}/{r['fitted']}", f"{r['identify']:.1f}", f"{r['design signal']:.1f}",
                          f"{r['design controller']:.1f}", "yes" if r["held"] else "no", f"{r['reach']:.2f}")
            print(" | ".join(str(c) for c in (r["rig"], engine, f"{r['cart_mass']:+.1f}", f"{r['pole_mass']:+.1f}",
                                              f"{r['pole_half_length']:+.1f}", r["held"], f"{r['reach']:.2f}")),
                  flush=True)
    Console(width=200).print(table)


if __name__ == "__main__":
    main()
