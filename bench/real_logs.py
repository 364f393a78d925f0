"""Logs of real rigs: a real cart-pole's log fitted with its datasheet's facts, the held-out prediction, the fit's time
on one core beside simulated logs at other periods, and the rail-aware swing-up designed on the fit.

    python bench/real_logs.py [--log ../shared/real-logs/sensorsini-step-2022/log.csv] [--figures docs/figures]

The real log is SensorsINI's physical cart-pole (github.com/SensorsINI/physical-cartpole, its published parameters in
SensorsINI/CartPoleSimulation's ``cartpole_parameters.py``): a step-response experiment of 136 s at 20 ms, the command a
PWM duty in [-1, 1] that the authors scale by 4.5 N (``u_max``, measured with the cart alone), the pole 0.087 kg and
0.1975 m to its centre, the cart 0.230 kg, a rail of 0.198 m either side, cart friction about 4.6 N*s/m. Its first
20 s are fitted three ways: with the pole weighed (the cart's effective mass, with its motor's inertia, fitted),
with both masses weighed, and with neither; the readings near the rail's ends, and the contacts with its stops found
among them, are counted. Each fit runs in a fresh process pinned to one core (compilation included, invpend's
compilation cache off), as a user's first ``invpend identify`` would. The simulated logs are the heavy-cart rig of
``tests/identify/test_identify.py`` at 1, 5, 20 and 21 ms (20 s each, played in invpend); their error is the largest
of the masses' and the length's.

Closed-loop logs, as labs have them, of the lab rig of ``tests/identify/test_closed_loop.py`` built in MuJoCo: an LQR
balancing it at 1 kHz (25 s, the pole within +-0.05 rad, a dither of 0.5 V, volts at 2 N/V with the gain fitted and
the cart weighed) and an energy swing-up at 21 ms (25 s, PWM duty at 10 N), encoders and noise on the readings; each
fitted by ``invpend identify`` on one core, its errors, its held-out error beside the first guess's, and its time.
Long logs: the shared log whole (136 s) and a log of a million rows (1,000 s at 1 kHz, played in invpend): the time
and the peak memory (the process's maximum resident set).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import harness

HERE = Path(__file__).resolve().parents[1]
LOG = HERE.parent / "shared" / "real-logs" / "sensorsini-step-2022" / "log.csv"
PUBLISHED = {"pole_half_length": 0.1975, "pole_mass": 0.087, "cart_mass": 0.230, "cart_friction": 4.6}
FACTS = ["track_limit=0.198", "force_limit=4.5", "theta_counts=4096", "x_resolution=8.4e-5"]
"""The datasheet's facts: the rail, the force at full duty, the pole's 12-bit sensor, the cart's encoder step (the
smallest step in the log)."""
DUTY = ["--command-unit", "duty", "--command-gain", "4.5"]
"""The shared log's command: PWM duty, 4.5 N at full duty (the datasheet's)."""
WAYS = {"pole weighed": ["pole_mass=0.087"], "both weighed": ["pole_mass=0.087", "cart_mass=0.23"], "none weighed": []}
SIMULATED = textwrap.dedent("""\
    import json, sys, time
    sys.path[:0] = [sys.argv[2], sys.argv[2] + "/identify"]
    from test_identify import RIGS, _facts
    from invpend.identify.excite import excitation, play
    from invpend.identify.fit import identify
    period = float(sys.argv[1])
    true = RIGS_TRUE = __import__("invpend.rig.params", fromlist=["PlantParams"]).PlantParams(
        **RIGS["heavy-cart"]).replace(control_period=period)
    facts = _facts(true).replace(control_period=period)
    log = play(excitation(facts, 20.0), true, seed=0)
    t = time.perf_counter()
    fit = identify(log, facts)
    seconds = time.perf_counter() - t
    error = max(abs(fit.values[k] / getattr(true, k) - 1) for k in ("cart_mass", "pole_mass", "pole_half_length"))
    print(json.dumps({"seconds": seconds, "error": error, "rows": len(log.t), "segments": fit.segments}))
""")


def one_core(args: list[str], env: dict) -> tuple[float, subprocess.CompletedProcess]:
    """``python args`` in a process pinned to one core (the first this process may use), timed."""
    core = sorted(os.sched_getaffinity(0))[0]
    start = time.perf_counter()
    done = subprocess.run(["taskset", "-c", str(core), sys.executable, *args], env=env, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - start, done


MEASURED = textwrap.dedent("""\
    import atexit, resource, runpy, sys
    atexit.register(lambda: print(f"peak_mb {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f}",
                                  file=sys.stderr))
    sys.argv = ["invpend", *sys.argv[1:]]
    runpy.run_module("invpend", run_name="__main__")
""")
"""``python -m invpend ARGS`` that prints its peak memory on leaving."""
CLOSED = textwrap.dedent("""\
    import math, sys
    sys.path.insert(0, sys.argv[2])
    from identify.test_closed_loop import LAB, NOISE, VOLTS
    from invpend.controllers.registry import make_controller
    from invpend.identify.excite import play_closed_loop
    from invpend.identify.log import write_log
    from invpend.rig.params import PlantParams
    which, out = sys.argv[1], sys.argv[3]
    if which == "lqr":
        true = PlantParams(**LAB, control_period=0.001)
        log = play_closed_loop(make_controller("lqrd", true), true, 25.0, start=(0.0, 0.0, 0.03, 0.0), dither=0.5,
                               obs_noise=NOISE).scaled(1 / VOLTS)
    else:
        true = PlantParams(**LAB, control_period=0.021)
        log = play_closed_loop(make_controller("energy-lqrd", true), true, 25.0, dither=0.3,
                               obs_noise=NOISE).scaled(1 / true.force_limit)
    write_log(out, log)
""")
MILLION = textwrap.dedent("""\
    import sys
    import numpy as np
    from invpend.identify.excite import excitation, play
    from invpend.identify.log import write_log
    from invpend.rig.params import PlantParams
    true = PlantParams(cart_mass=0.8, pole_mass=0.12, pole_half_length=0.32, cart_friction=1.5, track_limit=0.4,
                       theta_counts=4096.0, x_resolution=2e-5, control_period=0.001)
    signal = excitation(true.replace(control_period=0.02), 100.0)
    command = np.tile(np.repeat(signal, 20), 10)  # 1,000 s at 1 kHz
    write_log(sys.argv[1], play(command, true))
""")


def measured(args: list[str], env: dict) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall s, peak MB, the process) of ``invpend ARGS`` on one core."""
    wall, done = one_core(["-c", MEASURED, *args], env)
    peak = float(done.stderr.rsplit("peak_mb ", 1)[1].split()[0])
    return wall, peak, done


def closed_loop(work: Path, env: dict) -> None:
    """The closed-loop logs' table (the module's docstring)."""
    truth = {"pole_half_length": 0.33, "pole_mass": 0.23, "cart_mass": 0.94}
    print("\n" + harness.head("closed-loop log (MuJoCo)", "rows", "segments", "wall s (1 core)", "peak MB",
                              "pole length", "pole mass", "cart mass", "held-out θ rms (rad) at the horizon",
                              "first guess's", "horizon (s)"))
    cases = {"lqr": ("LQR balancing, 1 kHz, volts", ["--command-unit", "V", "--command-limit", "5", "--set",
                                                     "cart_mass=0.94"]),
             "swing": ("energy swing-up, 21 ms, duty", ["--command-unit", "duty", "--command-gain", "10"])}
    for which, (label, flags) in cases.items():
        log = work / f"closed-{which}.csv"
        one_core(["-c", CLOSED, which, str(HERE / "tests"), str(log)], env)
        sets = [a for f in ("track_limit=0.4", "theta_counts=4096", "x_resolution=2e-5") for a in ("--set", f)]
        wall, peak, done = measured(["identify", str(log), *flags, *sets, "--out", str(work / f"{which}.toml"),
                                     "--json"], env)
        fit = json.loads(done.stdout)
        p = {r["parameter"]: r["value"] for r in fit["parameters"]}

        def error(name, p=p):
            return "fact" if name not in p else f"{p[name] / truth[name] - 1:+.1%}"

        print(f"| {label} | {len(log.read_text().splitlines()) - 1} | {fit['segments']} | {wall:.1f} | {peak:.0f} | "
              f"{error('pole_half_length')} | {error('pole_mass')} | {error('cart_mass')} | "
              f"{fit['held_out_rms_theta_rad']:.3g} | {fit['prior_rms_theta_rad']:.3g} | "
              f"{fit['held_out_horizon_s']:.3g} |")


def long_logs(log: Path, work: Path, env: dict) -> None:
    """The long logs' time and memory (the module's docstring)."""
    million = work / "million.csv"
    one_core(["-c", MILLION, str(million)], env)
    print("\n" + harness.head("long log", "rows", "wall s (1 core)", "peak MB", "segments"))
    for label, path, flags in (("the shared log, whole (136 s at 20 ms)", log,
                                [*DUTY, *(a for f in FACTS + WAYS["pole weighed"]
                                                            for a in ("--set", f))]),
                               ("a million rows (1,000 s at 1 kHz)", million,
                                ["--set", "track_limit=0.4", "--set", "theta_counts=4096", "--set",
                                 "x_resolution=2e-5"])):
        wall, peak, done = measured(["identify", str(path), *flags, "--out", str(work / "long.toml"), "--json"], env)
        fit = json.loads(done.stdout)
        print(f"| {label} | {len(path.read_text().splitlines()) - 1} | {wall:.1f} | {peak:.0f} | {fit['segments']} |")


def contacts(path: Path) -> str:
    """How many of the log's readings are near the rail's ends, and in how many periods its cart strikes a stop."""
    from invpend.identify.fit import END_STOP, end_stop_contacts
    from invpend.identify.log import read_log

    log, rail = read_log(path), float(FACTS[0].split("=")[1])
    near = int((abs(log.x) >= rail - END_STOP).sum())
    return (f"Readings within {END_STOP * 1000:g} mm of the rail's ends: {near} of {len(log.t)}; periods with a "
            f"contact with a stop among them: {int(end_stop_contacts(log, rail).sum())}.\n")


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--log", type=Path, default=LOG)
    ap.add_argument("--figures", type=Path, help="write the held-out figure and the swing-up's response here")
    ap.add_argument("--seconds", type=float, default=20.0, help="the seconds of the real log fitted")
    args = ap.parse_args()
    if not args.log.is_file():
        raise SystemExit(f"no log at {args.log}: give its path with --log")
    env = {**os.environ, "PYTHONPATH": str(HERE / "src"), "INVPEND_COMPILATION_CACHE": "off"}
    work = Path(tempfile.mkdtemp(prefix="real-logs-"))
    rows = args.log.read_text().splitlines()
    head = work / "log.csv"
    head.write_text("\n".join(rows[: 1 + int(round(args.seconds / 0.02))]) + "\n")

    print(f"## {args.log.parent.name}: the first {args.seconds:g} s\n")
    print(contacts(head))
    print(harness.head("facts weighed", "wall s (1 core)", "pole length (m)", "cart mass (kg)", "cart friction (N*s/m)",
                       "lag (s)", "held-out rms x (mm)", "θ (°)", "identified"))
    fits = {}
    for way, weighed in WAYS.items():
        out = work / f"rig-{way.split()[0]}.toml"
        plot = [] if not args.figures or way != "pole weighed" else ["--plot", str(args.figures / "real-log-fit.png")]
        sets = [a for f in FACTS + weighed for a in ("--set", f)]
        wall, done = one_core(["-m", "invpend", "identify", str(head), *DUTY, *sets, "--out",
                               str(out), "--json", *plot], env)
        fit = json.loads(done.stdout)
        fits[way] = (out, fit)
        p = {r["parameter"]: r for r in fit["parameters"]}

        def cell(name, p=p):
            if name not in p:
                return "fact"
            return f"{p[name]['value']:.3g}{'' if p[name]['identified'] else ' (n.i.)'}"

        ident = sum(r["identified"] for r in fit["parameters"])
        print(f"| {way} | {wall:.1f} | {cell('pole_half_length')} | {cell('cart_mass')} | {cell('cart_friction')} "
              f"| {cell('actuator_lag')} | {fit['held_out_rms_x_m'] * 1000:.3g} | "
              f"{fit['held_out_rms_theta_rad'] * 57.2958:.3g} | {ident} of {len(fit['parameters'])} |")
    print(f"\nPublished: pole length {PUBLISHED['pole_half_length']} m, cart {PUBLISHED['cart_mass']} kg (weighed, "
          f"without its motor), cart friction {PUBLISHED['cart_friction']} N*s/m. The pole's zero: "
          f"{fits['pole weighed'][1]['theta_offset_rad'][0] * 57.2958:.2f}° off π. (n.i.: not identified.)\n")

    whole = work / "rig-whole.toml"
    wall, done = one_core(["-m", "invpend", "identify", str(args.log), *DUTY,
                           *(a for f in FACTS + WAYS["pole weighed"] for a in ("--set", f)), "--out", str(whole),
                           "--json"], env)
    fit = json.loads(done.stdout)
    p = {r["parameter"]: r for r in fit["parameters"]}
    print(f"The whole log ({fit['seconds_fitted'] + fit['seconds_held_out']:.0f} s, pole weighed): {wall:.1f} s on "
          f"one core, {fit['segments']} segments ({fit['seconds_in_segments']:.0f} s) fitted; pole length "
          f"{p['pole_half_length']['value']:.4g} m, cart mass {p['cart_mass']['value']:.3g} kg; held-out rms x "
          f"{fit['held_out_rms_x_m'] * 1000:.3g} mm, θ {fit['held_out_rms_theta_rad'] * 57.2958:.3g}°.\n")

    print(harness.head("simulated log (heavy-cart, 20 s)", "rows", "segments", "fit s (1 core, in process)",
                       "largest error"))
    script = work / "simulated.py"
    script.write_text(SIMULATED)
    for period in (0.001, 0.005, 0.02, 0.021):
        _, done = one_core([str(script), str(period), str(HERE / "tests")], env)
        r = json.loads(done.stdout.strip().splitlines()[-1])
        print(f"| {period * 1000:g} ms | {r['rows']} | {r['segments']} | {r['seconds']:.1f} | {r['error']:.2%} |")

    closed_loop(work, env)
    long_logs(args.log, work, env)

    rig, _ = fits["pole weighed"]
    plot = ["--plot", str(args.figures / "real-log-energy-lqr.png")] if args.figures else []
    wall, done = one_core(["-m", "invpend", "simulate", "--rig", str(rig), "--controller", "energy-lqr", "--duration",
                           "30", "--json", *plot], env)
    m = json.loads(done.stdout)
    print(f"\nenergy-lqr (rail-aware) designed on the fit (pole weighed), 30 s from hanging on the fitted model: "
          f"balanced {m['balanced']}, up at {m['swing_up_time']} s, the cart's reach {m['run_max_abs_x']:.3g} m of "
          f"{0.198:g} ({wall:.0f} s, the design included).")


if __name__ == "__main__":
    main()
