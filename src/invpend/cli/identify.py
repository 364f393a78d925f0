"""``invpend identify`` and ``excite``: a rig's model from its log, and the signal that makes the log."""

from __future__ import annotations

import json
import math
import sys

from invpend.cli.common import (
    _count,
    _json_safe,
    _positive_float,
    _rig_file,
    check_figure,
    check_writable,
    console,
)
from invpend.errors import UsageError
from invpend.host.files import check_apart


def _facts(args) -> tuple:
    """(the rig's known plant, the names given): ``--rig``'s plant (else the paper's) with ``--set``'s values."""
    from invpend.rig.params import PlantParams

    rig = _rig_file(args) if getattr(args, "rig", None) else None
    given = tuple(a.split("=", 1)[0].strip() for a in args.set or [])
    if rig is not None:  # a rig file's facts are facts too (its force limit not to be replaced)
        given = (*given, *rig.facts)
    return (rig.plant if rig is not None else PlantParams()).with_assignments(args.set or []), given


def _command_gain_and_limit(args, facts, given) -> tuple[float | None, float | None]:
    """``--command-unit``, ``--command-gain`` and ``--command-limit`` against the force limit
    (:func:`invpend.identify.parameters.gain_and_limit`)."""
    from invpend.identify.parameters import gain_and_limit

    return gain_and_limit(args.command_unit, args.command_gain, args.command_limit, facts.force_limit,
                          "force_limit" in given)


def cmd_identify(args) -> int:
    from invpend.identify.parameters import FITTED, check_gain_or_mass
    from invpend.identify.prepare import prepared

    facts, given = _facts(args)
    check_writable(args.out, "rig file")
    check_figure(args.plot, "fit figure")
    check_apart({"rig file (--out)": args.out, "fit figure (--plot)": args.plot},
                {"rig file (--rig)": args.rig, **{f"log {path}": path for path in args.log}})
    gain, limit = _command_gain_and_limit(args, facts, given)
    check_gain_or_mass(gain, given)
    say = None if args.json else (lambda line: print(line, file=sys.stderr, flush=True))
    logs, offsets, notes = prepared(args.log, facts, gain, limit, args.command_unit, say)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    from invpend.identify.fit import identify
    from invpend.identify.report import plot_fit, rig_file, summary
    from invpend.rig.rigfile import write_rig

    known = tuple(n for n in given if n in FITTED)
    result = identify(logs, facts, known=known, command_gain=gain, command_limit=limit, progress=say)
    rig = rig_file(result, ", ".join(args.log), tuple(n for n in given if n not in FITTED) + known, gain, offsets,
                   limit, args.command_unit)
    write_rig(args.out, rig)
    if args.plot:
        plot_fit(result, args.plot)
    rows = summary(result)
    if args.json:
        print(json.dumps(_json_safe({"rig": args.out, "parameters": rows, **rig.fit})))
        return 0
    _print_fit(args.log, result, rows, offsets)
    for note in result.notes:
        print(f"note: {note}")
    if limit is not None and gain is None and not result.identified["command_gain"]:
        print(f"note: the force limit, {result.plant.force_limit:.3g} N, is the fitted gain times --command-limit, "
              f"and the log does not pin the gain down: weigh the cart (--set cart_mass=KG) or give --command-gain")
    print(f"wrote {args.out}" + (f" and {args.plot}" if args.plot else ""))
    return 0


def _print_fit(logs: list[str], result, rows: list[dict], offsets) -> None:
    """The fit's table: each parameter, its interval and whether the log pinned it down, under how it was fitted."""
    from rich.table import Table

    rms = result.held_out_rms
    rows_a_step = round(result.step / result.log_period)
    stepped = f", fitted in steps of {result.step * 1000:g} ms (each the mean of {rows_a_step} rows' commands)" \
        if rows_a_step > 1 else ""
    table = Table(title=f"{', '.join(logs)}: a row every {result.log_period * 1000:g} ms (jitter "
                        f"{result.jitter:.1%}){stepped}; {result.segments} segments of {result.used_seconds:.3g} s of "
                        f"the {result.fit_seconds:g} s fitted, {result.held_out_seconds:g} s held out (rms x "
                        f"{rms['x'] * 1000:.3g} mm, θ {math.degrees(rms['theta']):.3g}°); the pole's zero "
                        + ", ".join(f"{math.degrees(o):+.3g}° off" if o else "not read (the cart never still or steady)"
                                    for o in offsets))
    for col in ("parameter", "value", "95 % interval", "identified"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["parameter"], f"{r['value']:.4g}", f"{r['low']:.4g} – {r['high']:.4g}",
                      "yes" if r["identified"] else "no: the log does not pin it down")
    console().print(table)


def _add_identify(sub) -> None:
    idf = sub.add_parser("identify", help="fit a rig's masses, length, frictions, lag and dead zone to its log")
    idf.add_argument("log", metavar="LOG.csv", nargs="+",
                     help="t,command,x,theta, a row every period of the rig's log, 0.5 to 50 ms (s, N or the "
                     "command's unit, m, rad); several logs (of one period) are fitted together, and the end of the "
                     "last is held out")
    idf.add_argument("--out", required=True, metavar="RIG.toml", help="the rig file to write")
    idf.add_argument("--set", action="append", metavar="NAME=VALUE",
                     help="a fact of the rig, not fitted: the rail (track_limit), force_limit, x_resolution, "
                     "theta_counts; a fitted parameter given here is held at its value (repeatable)")
    idf.add_argument("--rig", metavar="RIG.toml", help="a rig file whose plant holds the facts and the first guess")
    _add_command_unit(idf, "the log's command", "a fact (1 for newtons); without it a command in V or duty has its "
                      "gain fitted, which needs a weighed mass (--set pole_mass=KG)")
    idf.add_argument("--plot", metavar="FIT.png", help="draw the held-out log beside the fitted rig's prediction")
    idf.add_argument("--json", action="store_true", help="print the fit as JSON")
    idf.set_defaults(func=cmd_identify)


def cmd_excite(args) -> int:
    from invpend.identify.excite import excitation
    from invpend.identify.parameters import with_command_limit

    guess, given = _facts(args)
    gain, limit = _command_gain_and_limit(args, guess, given)
    if gain is None:
        raise UsageError("a signal in V or duty needs its gain, newtons per unit (a guess will do): --command-gain")
    guess = with_command_limit(guess, gain, limit)
    identified = bool(args.rig) and bool(_rig_file(args).intervals)
    check_writable(args.out, "signal")
    check_apart({"signal (--out)": args.out}, {"rig file (--rig)": args.rig, "true rig (--simulate)": args.simulate})
    if not (math.isfinite(args.noise) and args.noise >= 0):
        raise UsageError(f"--noise must be a finite number >= 0, got {args.noise:g}")
    if args.noise and not args.simulate:
        raise UsageError("--noise is --simulate's sensor noise: give it with --simulate TRUE_RIG.toml")
    true = None
    if args.simulate:
        from invpend.rig.rigfile import load_rig

        # the signal is played at its own period: the rig's log of it comes at that period
        true = load_rig(args.simulate).plant.replace(control_period=guess.control_period)
    if args.engine == "mujoco" and true is None:
        raise UsageError("--engine mujoco goes with --simulate TRUE_RIG.toml")
    command = excitation(guess, args.duration, args.margin, args.seed, identified=identified)
    from invpend.identify.log import write_log, write_signal

    if true is None:
        import numpy as np

        write_signal(args.out, np.arange(len(command)) * guess.control_period, command / gain)
        unit = "" if args.command_unit == "N" else f" ({np.max(np.abs(command)) / gain:.3g} {args.command_unit})"
        print(f"wrote {args.out}: {args.duration:g} s, peak {np.max(np.abs(command)):.3g} N{unit}")
        return 0
    from invpend.identify.excite import play, play_mujoco

    log = (play_mujoco if args.engine == "mujoco" else play)(command, true, obs_noise=args.noise, seed=args.seed)
    write_log(args.out, log.scaled(1.0 / gain))
    print(f"wrote {args.out}: the log of {args.simulate} ({args.engine}), max |x| {max(abs(log.x)):.3g} m")
    return 0


def _add_command_unit(parser, what: str, gain_help: str) -> None:
    """``--command-unit``, ``--command-gain`` and ``--command-limit``: a rig commanded in newtons, volts or duty."""
    parser.add_argument("--command-unit", choices=("N", "V", "duty"), default="N",
                        help=f"{what}: newtons (the default), volts or PWM duty")
    parser.add_argument("--command-gain", type=float, metavar="N_PER_UNIT",
                        help=f"newtons per unit of the command, {gain_help}")
    parser.add_argument("--command-limit", type=float, metavar="LIMIT",
                        help="the command's largest value in its own unit (the supply's volts; 1 for PWM duty unless "
                        "given): the force limit is the gain times it (else --set force_limit=N, in newtons; both "
                        "together give the gain)")


def _add_excite(sub) -> None:
    ex = sub.add_parser("excite", help="an excitation signal for a rig, rich enough to identify it, inside its rail")
    ex.add_argument("--rig", metavar="RIG.toml", help="the rig as far as it is known (its rail, force limit, a guess "
                    "of the rest); default: the paper's plant with --set. A rig file invpend identify wrote gives a "
                    "stronger signal, its values being known to about 10 %%: a second stage")
    ex.add_argument("--set", action="append", metavar="NAME=VALUE", help="a parameter of the guessed rig (repeatable)")
    ex.add_argument("--duration", type=_positive_float, default=20.0, metavar="SECONDS", help="default 20")
    ex.add_argument("--margin", type=float, default=0.25,
                    help="the share of the rail kept free on the guessed rig and its variants (default 0.25)")
    ex.add_argument("--seed", type=_count, default=0, help="the multisine's phases (and --simulate's sensor noise)")
    ex.add_argument("--out", required=True, metavar="SIGNAL.csv", help="t,command; with --simulate the log")
    ex.add_argument("--simulate", metavar="TRUE_RIG.toml",
                    help="write the log (t,command,x,theta) that this simulated rig gives for the signal instead")
    ex.add_argument("--engine", choices=("invpend", "mujoco"), default="invpend",
                    help="what simulates --simulate's rig (mujoco: the compare extra's engine)")
    ex.add_argument("--noise", type=float, default=0.0, metavar="SD",
                    help="--simulate's sensor noise on x and theta before the encoders (m, rad)")
    _add_command_unit(ex, "the signal's command (and --simulate's log's)",
                      "which a signal in V or duty needs (a guess will do: the signal is the force over it)")
    ex.set_defaults(func=cmd_excite)
