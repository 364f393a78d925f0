"""``invpend export``, ``run`` and ``emulate``: a controller onto the rig, the rig driven, a rig emulated."""

from __future__ import annotations

import json
import math
import sys

from invpend.cli.common import _count, _json_safe, _positive_float, _rig_file, check_writable
from invpend.controllers.registry import help_text as controller_help
from invpend.errors import UsageError
from invpend.host.files import check_apart


def cmd_export(args) -> int:
    from invpend.export import export, export_controller

    if (args.run is None) == (args.controller is None):
        raise UsageError("give a run folder DIR (its trained policy) or --controller NAME --rig RIG.toml, one of them")
    if args.controller is not None and args.controller.startswith("policy:") and args.run is None:
        args.run, args.controller = args.controller.split(":", 1)[1], None  # a trained policy, as simulate names it
    if args.controller is not None:
        if args.rig is None:
            raise UsageError("--controller exports for a rig: give --rig RIG.toml (its plant, period and command unit)")
        written = export_controller(args.controller, _rig_file(args), args.rig, args.format, args.out)
    else:
        rig = _rig_file(args) if args.rig else None
        written = export(args.run, args.format, args.out, rig, args.rig)
    if args.json:
        print(json.dumps({"format": args.format, "run": args.run, "written": [str(p) for p in written]}))
    else:
        print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _add_export(sub) -> None:
    ex = sub.add_parser("export", help="write a trained policy as ONNX or C, or a classical controller as C for a rig")
    ex.add_argument("run", metavar="DIR", nargs="?",
                    help="a run folder, or one seed-N folder of a run of several seeds")
    ex.add_argument("--controller", metavar="NAME", help="a controller of the registry (pid, lqr, lqrd, energy-lqr, "
                    "energy-lqrd) as C99 for --rig's microcontroller: invpend_init/invpend_step/invpend_fault, in the "
                    "rig's command unit; policy:DIR is the run folder DIR")
    ex.add_argument("--rig", metavar="RIG.toml", help="the rig it is exported for (its units, encoders and limits; "
                    "with --controller also its design); a policy's default: the run's own rig file or plant")
    ex.add_argument("--format", required=True, help="onnx (policy.onnx) or c (policy.c and policy.h beside it)")
    ex.add_argument("--out", required=True, metavar="PATH", help="the file to write")
    ex.add_argument("--json", action="store_true", help="print the files written as JSON")
    ex.set_defaults(func=cmd_export)


def cmd_run(args) -> int:
    import signal

    from invpend.controllers.registry import check_name
    from invpend.deploy.session import run

    if (args.controller is None) == (args.play is None):
        raise UsageError("give --controller NAME or --play SIGNAL.csv, one of them")
    if args.controller:
        check_name(args.controller)
    rig = _rig_file(args)
    check_writable(args.log, "log")
    check_apart({"log (--log)": args.log}, {"rig file (--rig)": args.rig, "signal (--play)": args.play})
    # a terminated run ends as Ctrl-C does: the rig disabled and the log closed first
    previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
    err = sys.stderr

    def progress(row):
        if not args.json:
            print(f"\r  t {row['t']:5.0f}/{row['duration']:g} s  x {row['x']:+.3f} m  theta {row['theta']:+.3f} rad  "
                  f"lost {row['lost']}", end="", file=err, flush=True)

    def announce(notes):
        for note in notes:
            print(f"note: {note}", file=err)

    try:
        result = run(rig, args.link, args.duration, args.log, args.controller, args.play, not args.no_guard,
                     progress, announce, realtime=not args.no_realtime)
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = result.summary()
    if args.json:
        print(json.dumps(_json_safe(summary)))
    else:
        print("", file=err)
        timing = ", ".join(f"{name.replace('_', ' ')} p50/p99/max {_ms(summary[name])}"
                           for name in ("start_error", "round_trip"))
        swing = summary["swing_up_time_s"]
        print(f"{'balanced' if summary['balanced'] else 'not balanced'}"
              + (f", swung up in {swing:.2f} s" if swing is not None else "")
              + f"; max |x| {summary['max_abs_x_m'] or 0:.3f} m; {summary['rows']} rows, {summary['lost']} lost, "
              f"{summary['guarded']} guarded; {timing}; log {args.log}")
    if result.reason is not None:
        print(f"invpend: stopped: {result.reason}", file=sys.stderr)
    return result.exit_code


def _ms(stats: dict) -> str:
    return "/".join("—" if stats[k] is None else f"{stats[k]:.3g}" for k in ("p50_ms", "p99_ms", "max_ms")) + " ms"


def _add_run(sub) -> None:
    rn = sub.add_parser("run", help="drive a real rig (or invpend emulate's) in real time over a serial or UDP link")
    rn.add_argument("--rig", required=True, metavar="RIG.toml", help="the rig file: its period, encoders, command "
                    "unit and limits, which the rig's hello must match")
    rn.add_argument("--link", required=True, metavar="LINK", help="udp:HOST:PORT or serial:PORT@BAUD")
    rn.add_argument("--controller", help=controller_help() + " (designed on the rig file's plant)")
    rn.add_argument("--play", metavar="SIGNAL.csv", help="play this signal of invpend excite open loop instead")
    rn.add_argument("--duration", type=_positive_float, default=25.0, metavar="SECONDS", help="default 25")
    rn.add_argument("--log", required=True, metavar="RUN.csv", help="the run's log, invpend identify's format "
                    "with the loop's own columns")
    rn.add_argument("--no-guard", action="store_true", help="no software limit at the rail (the end switches still "
                    "stop the run)")
    rn.add_argument("--no-realtime", action="store_true", help="do not ask for real-time (SCHED_FIFO) scheduling, "
                    "which the loop asks for by default while it drives the rig")
    rn.add_argument("--json", action="store_true", help="print the summary as JSON")
    rn.set_defaults(func=cmd_run)


def cmd_emulate(args) -> int:
    from invpend.deploy.emulator import Emulator, LinkEffects
    from invpend.deploy.link import open_rig_side

    rig = _rig_file(args)
    plant = rig.plant.with_assignments(args.set or [])
    effects = LinkEffects(args.latency, args.jitter, args.drop, args.seed)
    if args.engine == "mujoco":
        try:
            import mujoco  # noqa: F401
        except ImportError:
            raise UsageError("--engine mujoco needs mujoco: pip install 'invpend[compare]'") from None
    side = open_rig_side(args.link)
    try:
        emulator = Emulator(plant, rig.command, side, effects, args.engine)
        print(f"emulating {args.rig} on {side.where} ({args.engine}; Ctrl-C ends it)", flush=True)
        served = emulator.serve(args.duration if args.duration else math.inf)
    except KeyboardInterrupt:
        return 0
    finally:
        side.close()
    print(f"served {served['readings']} readings, {served['commands']} commands", flush=True)
    return 0


def _add_emulate(sub) -> None:
    em = sub.add_parser("emulate", help="play a rig in real time behind the link, to rehearse invpend run on")
    em.add_argument("--rig", required=True, metavar="RIG.toml", help="the rig to play, every effect of its plant")
    em.add_argument("--link", default="udp:127.0.0.1:9870", metavar="LINK",
                    help="udp:HOST:PORT to listen on (default udp:127.0.0.1:9870), or pty for a serial port")
    em.add_argument("--set", action="append", metavar="NAME=VALUE", help="a parameter of the played plant, "
                    "beside the rig file's (repeatable): the true rig, where the file is the model")
    em.add_argument("--engine", choices=("invpend", "mujoco"), default="invpend",
                    help="what plays the plant: invpend's rig step (the default) or MuJoCo (the compare extra)")
    em.add_argument("--latency", type=float, default=0.0, metavar="S", help="each reply's delay (default 0)")
    em.add_argument("--jitter", type=float, default=0.0, metavar="S", help="a further delay, uniform to S")
    em.add_argument("--drop", type=float, default=0.0, metavar="P", help="the share of frames lost each way")
    em.add_argument("--seed", type=_count, default=0, help="which frames are lost, and the jitter's draws")
    em.add_argument("--duration", type=_positive_float, metavar="SECONDS", help="end after this long (default: "
                    "until Ctrl-C)")
    em.set_defaults(func=cmd_emulate)
