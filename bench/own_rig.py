"""From an unknown rig to a controller that holds it: the seconds of rig data used, how close the fit comes, the wall
time from the logs to the designed controller, and whether it holds the rig, for the rigs of
``tests/test_identify.py`` in invpend and in MuJoCo (an engine that is not this project's; its dry friction sticks).

    python bench/own_rig.py [--engines invpend mujoco] [--rigs heavy-cart long-pole light]

Each rig goes through what the guide's "Your own rig" describes: a cautious 10 s signal designed on a guess (the
paper's plant on the rig's rail, with its encoders), the first fit, a stronger 10 s signal designed on it, the fit of
both logs, and the rail-aware energy swing-up designed on that fit (``energy-lqr``), run for 30 s from hanging on the
true rig. Wall times are of this machine, in one process, compilation included.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_identify import RIGS, _facts, _holds  # noqa: E402  (the tests' rigs, held out of the design)

from invpend.controllers.registry import make_controller  # noqa: E402
from invpend.identify.excite import IDENTIFIED_VARIANTS, excitation, play, play_mujoco  # noqa: E402
from invpend.identify.fit import identify  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402


def run(name: str, engine: str) -> dict:
    true = PlantParams(**RIGS[name])
    facts = _facts(true)
    record = play_mujoco if engine == "mujoco" else play
    clock = {"identify": 0.0, "design signal": 0.0}
    t = time.perf_counter()
    first_signal = excitation(facts, 10.0)
    clock["design signal"] += time.perf_counter() - t
    first = record(first_signal, true)
    t = time.perf_counter()
    rough = identify(first, facts)
    clock["identify"] += time.perf_counter() - t
    t = time.perf_counter()
    second_signal = excitation(rough.plant, 10.0, seed=1, variants=IDENTIFIED_VARIANTS)
    clock["design signal"] += time.perf_counter() - t
    second = record(second_signal, true)
    t = time.perf_counter()
    fit = identify([first, second], facts, guess=rough.plant)
    clock["identify"] += time.perf_counter() - t
    t = time.perf_counter()
    controller = make_controller("energy-lqr", fit.plant)
    clock["design controller"] = time.perf_counter() - t
    held, reach = _holds(controller, true, engine)
    errors = {k: 100 * (fit.values[k] / getattr(true, k) - 1) for k in ("cart_mass", "pole_mass", "pole_half_length")}
    return {"rig": name, "engine": engine, "seconds": first.seconds + second.seconds, **errors, **clock,
            "held": held, "reach": reach / true.track_limit,
            "identified": sum(fit.identified.values()), "fitted": len(fit.identified)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engines", nargs="+", default=["invpend", "mujoco"])
    parser.add_argument("--rigs", nargs="+", default=list(RIGS))
    args = parser.parse_args()
    from rich.console import Console
    from rich.table import Table

    table = Table(title="from 20 s of an unknown rig to a controller")
    for col in ("rig", "engine", "s of data", "M err %", "m err %", "l err %", "identified", "identify s",
                "signals s", "controller s", "held 30 s", "max |x| / rail"):
        table.add_column(col)
    for engine in args.engines:
        for name in args.rigs:
            r = run(name, engine)
            table.add_row(r["rig"], r["engine"], f"{r['seconds']:g}", f"{r['cart_mass']:+.1f}",
                          f"{r['pole_mass']:+.1f}", f"{r['pole_half_length']:+.1f}",
                          f"{r['identified']}/{r['fitted']}", f"{r['identify']:.1f}", f"{r['design signal']:.1f}",
                          f"{r['design controller']:.1f}", "yes" if r["held"] else "no", f"{r['reach']:.2f}")
    Console(width=200).print(table)


if __name__ == "__main__":
    main()
