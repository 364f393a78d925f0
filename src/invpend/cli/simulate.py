"""``invpend simulate``, ``animate`` and ``robustness``: a controller run on a plant, drawn, mapped."""

from __future__ import annotations

import json
import math
import sys

from invpend.cli.common import (
    INITIAL_HELP,
    RIG_HELP,
    SEED_HELP,
    SET_HELP,
    _count,
    _json_safe,
    _make_dir,
    _positive_float,
    _positive_int,
    _print_metrics,
    _rig_plant,
    _simulated_plant,
    check_figure,
    check_writable,
    console,
)
from invpend.controllers.registry import help_text as controller_help
from invpend.errors import UsageError, shown
from invpend.host.files import check_apart, check_folder
from invpend.rig.disturbances import PAPER_NOISE_SEED, SCENARIOS
from invpend.rig.disturbances import help_text as scenario_help


def _closed_loop(args, forces=None):
    """The plant, the controller, its starting state and its trajectory, as ``simulate`` and ``animate`` run them."""
    from invpend.controllers.registry import default_initial
    from invpend.envs.task import initial_state
    from invpend.evaluation.simulate import simulate
    from invpend.rig.disturbances import scenario

    params, controller = _plant_and_controller(args, forces)
    duration = args.duration
    if duration is None:
        duration = len(forces) * params.control_period if forces is not None else 10.0
    initial = args.initial or default_initial(args.controller)
    traj = simulate(controller, params, scenario(args.scenario, args.seed), initial_state(initial), duration)
    return params, initial, duration, traj


def _plant_and_controller(args, forces=None):
    """The simulated plant and the controller, designed for (or assuming) ``--model`` on it."""
    from invpend.controllers.registry import make_controller

    nominal, params = _rig_plant(args), _simulated_plant(args)
    model = nominal.with_assignments(args.model or [])  # what the controller is designed for or assumes
    if not any(a.split("=", 1)[0].strip() == "track_limit" for a in args.model or []):
        model = model.replace(track_limit=params.track_limit)  # the rail is measured, not modelled
    # the controller runs in the rig's loop: at its period, whatever the model says
    model = model.replace(control_period=params.control_period)
    return params, make_controller(args.controller, model, forces)


def _judge(args) -> int:
    """``simulate --suite``: the controller on the validation suite's starts and pushes, held or not."""
    from invpend.envs.task import TaskConfig
    from invpend.training.validation import EPISODES, judge

    params, controller = _plant_and_controller(args)
    verdict = judge(controller, params, args.duration or TaskConfig().duration)
    held = int(verdict.held.sum())
    if args.json:
        print(json.dumps({"controller": args.controller, "held": held, "episodes": EPISODES,
                          "is_controller": verdict.controller,
                          "by_start": {k: {"held": h, "episodes": n} for k, (h, n) in verdict.by_start().items()},
                          "not_held": [n for n, h in zip(verdict.names, verdict.held, strict=True) if not h]}))
        return 0
    kinds = ", ".join(f"{kind} {h}/{n}" for kind, (h, n) in verdict.by_start().items())
    print(f"{args.controller}: held {held} of the validation suite's {EPISODES} starts and pushes ({kinds}): "
          f"{'a controller' if verdict.controller else 'not a controller'}")
    for name, h in zip(verdict.names, verdict.held, strict=True):
        if not h:
            print(f"  not held: {name}")
    return 0


def cmd_simulate(args) -> int:
    from invpend.controllers.registry import check_name

    check_name(args.controller)
    if args.suite:
        given = [flag for flag, value in (("--forces", args.forces), ("--scenario", args.scenario != "none"),
                                          ("--initial", args.initial), ("--out", args.out), ("--plot", args.plot))
                 if value]
        if given or args.controller == "open-loop":
            raise UsageError(f"--suite runs the validation suite's own starts and disturbances; drop "
                             f"{given[0] if given else '--controller open-loop'}")
    if args.controller == "open-loop" and args.forces is None:
        raise UsageError("--controller open-loop needs --forces FILE")
    if args.forces is not None and args.controller != "open-loop":
        raise UsageError("--forces goes with --controller open-loop")
    check_writable(args.out, "trajectory")
    check_figure(args.plot)
    check_apart({"trajectory (--out)": args.out, "plot (--plot)": args.plot},
                {"rig file": args.rig, "forces file": args.forces})
    from invpend.controllers import read_forces
    from invpend.evaluation.metrics import metrics

    forces = read_forces(args.forces, _simulated_plant(args).control_period) if args.forces else None
    if args.suite:
        return _judge(args)
    _, initial, duration, traj = _closed_loop(args, forces)
    m = metrics(traj)
    if args.out:
        traj.save_csv(args.out)
    if args.plot:
        from invpend.reproduction.plots import plot_response

        plot_response(traj, args.plot, f"{args.controller}, {args.scenario}, from {initial}")
    if args.json:
        record = {"controller": args.controller, "scenario": args.scenario, "initial": initial, "duration": duration,
                  **m.as_dict()}
        print(json.dumps(_json_safe(record)))
    else:
        _print_metrics(f"{args.controller} · {args.scenario} · from {initial} · {duration:g} s", m)
    return 0


def cmd_animate(args) -> int:
    if not args.out.lower().endswith(".gif"):
        raise UsageError(f"--out must name a .gif file, got {shown(args.out)}")
    from invpend.controllers.registry import CONTROLLERS, check_name

    if check_name(args.controller) == "open-loop":
        laws = ", ".join(name for name in CONTROLLERS if name != "open-loop")
        raise UsageError(f"animate takes a feedback controller: {laws} or policy:DIR")
    check_writable(args.out, "animation")
    from invpend.envs.render import check_frames, write_gif

    check_frames(args.duration, args.fps, _simulated_plant(args).control_period)

    params, _, _, traj = _closed_loop(args)
    frames = write_gif(traj, params, args.out, f"{args.controller}  {args.scenario}", args.fps)
    print(f"wrote {args.out}: {frames} frames, {traj.t[-1]:g} s")
    return 0


def _add_simulate(sub) -> None:
    sim = sub.add_parser("simulate", help="run one controller on the plant and report the paper's metrics")
    sim.add_argument("--controller", default="energy-lqr", help=controller_help("energy-lqr"))
    sim.add_argument("--forces", metavar="FILE", help="open loop: CSV with a 'force' column, one row per control "
                     "period (a 't' column, if there is one, must step by the rig's period)")
    sim.add_argument("--scenario", choices=SCENARIOS, default="none", help=scenario_help("none"))
    sim.add_argument("--seed", type=_count, default=PAPER_NOISE_SEED, help=SEED_HELP)
    sim.add_argument("--initial", choices=("hanging", "upright", "tilted"), help=INITIAL_HELP)
    sim.add_argument("--duration", type=_positive_float, metavar="SECONDS",
                     help="length of the run (default 10 s; open loop: the forces file's length)")
    sim.add_argument("--set", action="append", metavar="NAME=VALUE", help=SET_HELP)
    sim.add_argument("--model", action="append", metavar="NAME=VALUE",
                     help="a parameter of the model the controller is designed for (LQR, energy-LQR) or assumes "
                     "(the force limit a policy scales by); default: the nominal plant (--rig's, else the paper's) "
                     "on the simulated rail, as in the robustness maps")
    sim.add_argument("--rig", metavar="RIG.toml", help=RIG_HELP + "; --set and --model change it")
    sim.add_argument("--out", metavar="traj.csv", help="write the trajectory as CSV")
    sim.add_argument("--plot", metavar="traj.png", help="draw x, θ, ẋ, θ̇ against time")
    sim.add_argument("--json", action="store_true", help="print the metrics as JSON")
    sim.add_argument("--suite", action="store_true",
                     help="instead of one run: the validation suite's starts and pushes (near hanging, any angle, near "
                     "upright; noise, pulses, pushes), each --duration s (default 25), and how many the controller "
                     "holds: a controller holds all")
    sim.set_defaults(func=cmd_simulate)


def cmd_robustness(args) -> int:
    from rich.table import Table

    from invpend.evaluation.robustness import (
        check_duration,
        check_grid,
        mappable,
        parse_axis,
        robustness_map,
        write_csv,
    )
    from invpend.reproduction.plots import plot_robustness

    check_duration(args.duration)
    nominal = _rig_plant(args)
    axes = [parse_axis(g, nominal) for g in args.grid]
    check_grid(axes, nominal)
    for controller in args.controller:
        mappable(controller, nominal)
    out = _make_dir(check_folder(args.out, "results"))
    check_writable(str(out / "robustness.csv"), "results")
    import time

    maps = []
    for c in args.controller:  # a map of a policy compiles for tens of seconds: say what runs
        started = time.perf_counter()
        if not args.json:
            print(f"mapping {c}: {math.prod(len(a.values) for a in axes)} plants of {args.duration:g} s",
                  file=sys.stderr, flush=True)
        maps.append(robustness_map(c, axes, args.scenario, args.initial, args.duration, nominal))
        if not args.json:
            print(f"  held on {maps[-1].held_fraction:.0%} in {time.perf_counter() - started:.1f} s", file=sys.stderr,
                  flush=True)
    write_csv(out / "robustness.csv", maps)
    figures = [out / f"map-{i}-{m.controller.replace(':', '-').replace('/', '_')}.png" for i, m in enumerate(maps)]
    for m, figure in zip(maps, figures, strict=True):
        plot_robustness(m, figure)
    if args.json:
        records = [{"controller": m.controller, "initial": m.initial, "velocities": m.velocities,
                    "held_fraction": m.held_fraction, "figure": str(f)} for m, f in zip(maps, figures, strict=True)]
        print(json.dumps({"csv": str(out / "robustness.csv"), "points": len(maps[0].points),
                          "scenario": maps[0].scenario, "maps": records}))
        return 0
    table = Table(title=f"fraction of the grid held ({len(maps[0].points)} points, under {maps[0].scenario})")
    for col in ("controller", "start", "velocities", "held", "figure"):
        table.add_column(col)
    for m, figure in zip(maps, figures, strict=True):
        table.add_row(m.controller, m.initial, m.velocities, f"{m.held_fraction:.0%}", str(figure))
    console().print(table)
    return 0


def _add_robustness(sub) -> None:
    rb = sub.add_parser("robustness",
                        help="maps of where controllers hold the pole on plants that differ from the model")
    rb.add_argument("--controller", action="append", required=True, metavar="C",
                    help=f"{controller_help()} (repeatable; a map needs a feedback controller, not open-loop)")
    rb.add_argument("--grid", action="append", required=True, metavar="NAME=LO:HI:N",
                    help="a plant parameter (LO, HI may end in x: times nominal), obs_noise or action_delay")
    rb.add_argument("--out", required=True, metavar="DIR", help="robustness.csv and one figure per controller")
    rb.add_argument("--scenario", choices=SCENARIOS, default="pulse",
                    help="the disturbance every point runs under (default pulse: every map excites its controller)")
    rb.add_argument("--initial", choices=("hanging", "upright", "tilted"),
                    help="default: tilted (0.1 rad off upright) for pid, lqr and lqrd, else hanging")
    rb.add_argument("--duration", type=_positive_float, default=10.0, metavar="SECONDS",
                    help="each point's run (default 10)")
    rb.add_argument("--rig", metavar="RIG.toml", help=RIG_HELP)
    rb.add_argument("--json", action="store_true", help="print the maps' results as JSON")
    rb.set_defaults(func=cmd_robustness)


def _add_animate(sub) -> None:
    an = sub.add_parser("animate", help="draw the cart and pole over an experiment as a GIF")
    an.add_argument("--controller", default="energy-lqr", help=controller_help("energy-lqr"))
    an.add_argument("--scenario", choices=SCENARIOS, default="none", help=scenario_help("none"))
    an.add_argument("--seed", type=_count, default=PAPER_NOISE_SEED, help=SEED_HELP)
    an.add_argument("--initial", choices=("hanging", "upright"), help=INITIAL_HELP)
    an.add_argument("--duration", type=_positive_float, default=10.0, metavar="SECONDS", help="default 10")
    an.add_argument("--fps", type=_positive_int, default=25, help="frames per second of the GIF (default 25)")
    an.add_argument("--set", action="append", metavar="NAME=VALUE", help=SET_HELP)
    an.add_argument("--model", action="append", metavar="NAME=VALUE",
                    help="a parameter of the model the controller is designed for or assumes (repeatable)")
    an.add_argument("--rig", metavar="RIG.toml", help=RIG_HELP + "; --set and --model change it")
    an.add_argument("--out", required=True, metavar="pend.gif", help="the GIF to write")
    an.set_defaults(func=cmd_animate)
