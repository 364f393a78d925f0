"""The ``invpend`` command. It parses and checks the command line, calls one library function, and prints.

Errors a user can cause (:class:`~invpend.errors.InvpendError`) become one line on stderr with exit
code 2; anything else is a bug and keeps its traceback.

The library is imported inside each command, not at the top: importing JAX, flax and matplotlib
takes about 1.5 s here, which a bad flag or ``--help`` should not pay (measured: ``invpend frobnicate``
answers in 0.2 s this way).
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import sys
from pathlib import Path

from invpend.agents import AGENTS, IMPROVEMENTS
from invpend.controllers.registry import help_text as controller_help
from invpend.errors import InvpendError, UsageError, shown
from invpend.host.files import check_apart, check_folder
from invpend.rig.disturbances import PAPER_NOISE_SEED, SCENARIOS
from invpend.rig.disturbances import help_text as scenario_help

RIG_HELP = "a rig file (invpend identify writes one): its plant is the nominal one"
SEED_HELP = "the disturbance's seed (default 23341)"
INITIAL_HELP = "starting state (default: upright for the balance controllers pid, lqr and lqrd, hanging otherwise)"
SET_HELP = "a parameter of the simulated plant (repeatable); the controller keeps its model"
EXIT_USAGE = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
MAX_SEEDS = 1000
"""The most seeds one command trains."""
WRITE_FAILURES = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT, errno.EFBIG}
"""The errors of a write that fails for the machine's reasons, answered in one line: the disk is full, the folder
read-only or not ours, the file too large."""
"""What a Unix tool killed by SIGPIPE gives: the reader (``| head``) closed the pipe before the output ended."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse prints usage over several lines; we want one line
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {shown(text)}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {shown(text)}") from None


def _positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {shown(text)}")
    return value


def _count(text: str) -> int:
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {shown(text)}")
    return value


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {shown(text)}") from None
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0, got {shown(text)}")
    if len(seeds) > MAX_SEEDS:
        raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds at once, got {len(seeds)}")
    return seeds


def check_writable(path: str | None, what: str) -> None:
    """Fail before any work if ``path`` cannot be written."""
    if path is None:
        return
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise UsageError(f"cannot write {what} {path}: it is a directory")
    if not parent.is_dir():
        raise UsageError(f"cannot write {what} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UsageError(f"cannot write {what} {path}: permission denied")


FIGURE_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")
"""The file types a figure is drawn as (matplotlib's savefig, by the file's suffix)."""


def check_figure(path: str | None, what: str = "plot") -> None:
    """Fail before any work if ``path`` cannot be written or does not end in a figure's file type."""
    if path is None:
        return
    check_writable(path, what)
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise UsageError(f"cannot draw {what} {path}: its name must end in one of .{', .'.join(FIGURE_FORMATS)}")


def _make_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create {path}: {e.strerror}") from None
    return path


def _json_safe(value):
    """NaN has no JSON spelling: it becomes null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def console(stderr: bool = False):
    """Where the command prints its tables: a terminal's width, or, written to a pipe or a file, as wide as each
    table needs (rich would cut it to 80 columns)."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else 100_000)


def _print_metrics(title: str, m) -> None:
    from rich.table import Table

    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in m.as_dict().items():
        if isinstance(value, float):
            text = "—" if math.isnan(value) else f"{value:.4g}"
        elif isinstance(value, list):
            text = ", ".join("—" if math.isnan(v) else f"{v:.3g}" for v in value) or "—"
        else:
            text = str(value)
        table.add_row(key, text)
    console().print(table)


def _rig_file(args):
    """``--rig``'s rig file, refused where ``--controller`` is designed on what its log did not identify."""
    from invpend.controllers.registry import check_design
    from invpend.rig.rigfile import load_rig

    rig = load_rig(args.rig)
    controller = getattr(args, "controller", None)
    for name in controller if isinstance(controller, list) else [controller]:
        if isinstance(name, str):
            check_design(name, rig, args.rig)
    return rig


def _note_unidentified(path: str, consequence: str) -> None:
    """A note on stderr naming what the rig file's log did not identify of a design's needs, and what follows."""
    from invpend.rig.rigfile import load_rig

    rig = load_rig(path)
    missing = rig.unidentified(("cart_mass", "pole_mass", "pole_half_length"))
    if missing:
        print(f"note: rig file {path}: its log did not identify {', '.join(missing)}; {consequence}", file=sys.stderr)


def _rig_plant(args):
    """The nominal plant: ``--rig``'s, else the paper's."""
    from invpend.rig.params import PlantParams

    return _rig_file(args).plant if getattr(args, "rig", None) else PlantParams()


def _simulated_plant(args):
    """The plant ``simulate`` and ``animate`` run: the rig file's (or the paper's) with ``--set``."""
    return _rig_plant(args).with_assignments(args.set or [])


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


def _train_flags(args) -> dict:
    """Every flag of ``invpend train`` that sets the run, by its name on the command line: None where not given."""
    names = ["config", "rig", "out", "seed", "seeds", "total_steps", "stop", "checkpoint_every", "eval_every",
             "patience", "randomize", "validate_on", "validate_ranges", "randomize_from", "warmup", "track_guard",
             "policy_guard", "past_commands",
             *IMPROVEMENTS]
    flags = {f"--{name.replace('_', '-')}": getattr(args, name) for name in names}
    flags["--agent"], flags["--preset"] = args.agent, args.preset
    return flags


def _train_target(args):
    """(configuration, seeds or None, run folder, resume?) from the command line."""
    from invpend.runs.config_file import agent_of, resolve
    from invpend.runs.runner import new_run_folder, resumed_run

    if args.resume:
        given = [flag for flag, value in _train_flags(args).items() if value is not None]
        cfg, seeds = resumed_run(Path(args.resume), args.max_episodes, given)
        return cfg, seeds, Path(args.resume), True
    if args.seeds and args.seed is not None:
        raise UsageError("give --seed N or --seeds A,B,C, not both")
    agent_values = {k: getattr(args, k) for k in IMPROVEMENTS} | {"past_commands": args.past_commands}
    cfg = resolve(agent_of(args.agent, args.config), args.preset or "paper", args.config, agent_values, rig=args.rig,
                  max_episodes=args.max_episodes, total_steps=args.total_steps,
                  checkpoint_every=args.checkpoint_every, stop=args.stop,
                  seed=args.seed, eval_every=args.eval_every, patience=args.patience,
                  randomize=tuple(args.randomize) if args.randomize else None, validate_on=args.validate_on,
                  validate_ranges=tuple(args.validate_ranges) if args.validate_ranges else None,
                  randomize_from=args.randomize_from, warmup=args.warmup, track_guard=args.track_guard,
                  policy_guard=args.policy_guard)
    return cfg, args.seeds, new_run_folder(Path(args.out or f"runs/{cfg.agent}")), False


def cmd_train(args) -> int:
    from invpend.host.xla import single_threaded

    single_threaded()
    if args.tensorboard:
        from invpend.runs.logs import check_available

        check_available()
    from invpend.runs.pool import train_seeds
    from invpend.runs.stopping import Diverged, RunStatus

    cfg, seeds, out, resume = _train_target(args)
    if args.rig and not resume:
        _note_unidentified(args.rig, "the policy trains on the fit's guesses of them")
    try:
        if seeds:
            log = console(stderr=True)
            log.print(f"training {cfg.agent} on seeds {', '.join(map(str, seeds))} into {out}/seed-N")
            results = train_seeds(cfg, seeds, out, resume=resume, tensorboard=args.tensorboard,
                                  on_progress=lambda s, how: log.print(f"  seed {s}: stopped by {how}"))
        else:
            results = {cfg.seed: _train_with_bar(cfg, out, resume, args.tensorboard, bar_on_stderr=args.json)}
        _print_summary(results, args.json)
        if any(r.stopped_by == RunStatus.INTERRUPTED for r in results.values()):
            return EXIT_INTERRUPTED
    except Diverged as e:
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _train_with_bar(cfg, out, resume, tensorboard, bar_on_stderr=False):
    from invpend.runs.display import shown_while_training
    from invpend.runs.runner import train

    with shown_while_training(cfg, True, stream=sys.stderr if bar_on_stderr else sys.stdout) as on_episode:
        return train(cfg, out, resume=resume, callback=on_episode, tensorboard=tensorboard)


def _print_summary(results: dict, as_json: bool = False) -> None:
    from rich.table import Table

    records = [{"seed": seed, "episodes": len(r.rows), "paper_criterion_first_met": r.first_paper,
                "first_behavioural_success": r.first_success, "first_controller": r.first_controller,
                "stopped_by": str(r.stopped_by),
                "wall_s": r.rows[-1]["wall_s"] if r.rows else 0.0, "folder": str(r.out)} for seed, r in results.items()]
    if as_json:
        print(json.dumps({"runs": records}))
        return
    table = Table(title="training")
    for col in ("seed", "episodes", "paper criterion first met", "first behavioural success", "first controller",
                "stopped by", "wall s", "folder"):
        table.add_column(col)
    for r in records:
        table.add_row(str(r["seed"]), str(r["episodes"]), str(r["paper_criterion_first_met"] or "—"),
                      str(r["first_behavioural_success"] or "—"), str(r["first_controller"] or "—"), r["stopped_by"],
                      f"{r['wall_s']:.1f}", r["folder"])
    console().print(table)


def cmd_reproduce(args) -> int:
    from invpend.host.xla import single_threaded

    single_threaded()
    if args.publish is not None and not args.publish.is_dir():
        raise UsageError(f"--publish {args.publish}: no such folder")
    if args.address and args.backend != "ray":
        raise UsageError("--address names a Ray cluster; it goes with --backend ray")
    out = _make_dir(check_folder(args.out, "the report"))
    check_writable(str(out / "report.md"), "report")
    from invpend.reproduction.reproduce import Plan, reproduce
    from invpend.runs.stopping import Diverged

    plan = Plan.quick_plan(args.seeds or 3) if args.quick else Plan.full(args.seeds)
    try:
        reproduce(out, plan, log=lambda text: print(text, file=sys.stderr, flush=True), backend=args.backend,
                  workers=args.workers, address=args.address, command=" ".join(["invpend", *sys.argv[1:]]),
                  publish=args.publish)
    except Diverged as e:
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def cmd_sweep(args) -> int:
    from invpend.host.xla import single_threaded

    single_threaded()
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from invpend.runs.stopping import RunStatus
    from invpend.runs.sweep import load_grid, run_sweep

    jobs = load_grid(args.grid)  # every bad value is found here, before any run starts
    if args.address and args.backend != "ray":
        raise UsageError("--address names a Ray cluster; it goes with --backend ray")
    out = _make_dir(check_folder(args.out, "the sweep's runs"))
    check_writable(str(out / "results.csv"), "results")
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[last]}")) as bar:
        task = bar.add_task(f"sweep ({args.backend})", total=len(jobs), last="")

        def on_done(job, row):
            bar.update(task, advance=1, last=f"{job.cell} seed {job.seed}: {row.get('status')}")

        result = run_sweep(jobs, out, args.backend, args.workers, args.address, on_done=on_done)
    failed = sum(not RunStatus.of(str(r.get("status", RunStatus.FAILED))).finished for r in result.rows)
    solved = sum(bool(r.get("solved")) for r in result.rows)
    print(f"{len(result.rows)} runs ({solved} solved, {failed} failed or diverged): {out / 'results.csv'}")
    return 0


def cmd_animate(args) -> int:
    if not args.out.lower().endswith(".gif"):
        raise UsageError(f"--out must name a .gif file, got {shown(args.out)}")
    from invpend.controllers.registry import check_name

    if check_name(args.controller) == "open-loop":
        raise UsageError("animate takes a feedback controller: pid, lqr, lqrd, energy-lqr, energy-lqrd or policy:DIR")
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


def _add_stop_flags(tr) -> None:
    """``train``'s flags for how a run stops and which policy it keeps."""
    tr.add_argument("--stop", help="controller (default): the first policy that holds the validation suite's "
                    "starts and pushes; first-success: the first behavioural success from hanging (the paper's "
                    "comparison; --preset hardware's, with its patience); paper: the paper's average-reward "
                    "criterion; none: all episodes")
    tr.add_argument("--eval-every", type=_count, dest="eval_every", metavar="K",
                    help="also score the policy on the validation suite every K episodes (it is scored after every "
                    "successful one) and keep the best as policy.npz (default 5 with --preset fast or efficient, 1 "
                    "with hardware, else 0)")
    tr.add_argument("--patience", type=_count, metavar="N",
                    help="stop N evaluations after the first controller (with --stop first-success: the first "
                    "success) without a better rank (default 50 with --preset hardware, else 0: stop there)")


def _add_train(sub) -> None:
    tr = sub.add_parser("train", help="train an agent (DDPG, improved DDPG, TD3, SAC) to swing up and balance")
    tr.add_argument("--agent", choices=AGENTS, help="; ".join(
        f"{name}: {r.summary}" for name, r in AGENTS.items()) + " (default improved-ddpg)")
    tr.add_argument("--preset",
                    help="paper (default, so that a run that names no preset is the paper's experiment, which this "
                    "project reproduces: about 400 episodes, tens of minutes; a first try wants --preset efficient): "
                    "the paper's hyperparameters; fast: ours, solves in tens of episodes; "
                    "efficient: ours, the fast preset with the track's ends guarded and hidden layers of 64 and 64: "
                    "solves in about eight episodes (median), in seconds; "
                    "hardware: ours, the fast preset on plants drawn from every effect of a real rig at once, "
                    "observing its last 3 commands, validated on drawn plants after every episode")
    tr.add_argument("--seed", type=_count, help="one seed (default 0)")
    tr.add_argument("--seeds", type=_seed_list, metavar="A,B,C", help="several seeds, in parallel, into DIR/seed-N")
    tr.add_argument("--out", metavar="DIR", help="run folder (default runs/AGENT); must be new or empty")
    tr.add_argument("--max-episodes", type=_positive_int, dest="max_episodes", help="default 500")
    tr.add_argument("--total-steps", type=_positive_int, dest="total_steps", metavar="N",
                    help="also stop once the run's environment steps reach N, after the episode under way "
                    "(SB3's total_timesteps; default: none)")
    _add_stop_flags(tr)
    tr.add_argument("--checkpoint-every", type=_positive_int, dest="checkpoint_every", metavar="K", help="default 10")
    tr.add_argument("--randomize", action="append", metavar="NAME=LO:HI",
                    help="draw this plant parameter, obs_noise or action_delay afresh each training episode "
                    "(repeatable; LO, HI may end in x: times nominal)")
    tr.add_argument("--randomize-from", dest="randomize_from", metavar="WHEN",
                    help="start: drawn plants from the first episode (default); success: the nominal plant until "
                    "the first behavioural success, then drawn plants (a curriculum; --preset hardware's)")
    tr.add_argument("--validate-on", dest="validate_on", metavar="WHERE",
                    help="nominal (default): the validation suite on the nominal plant; randomised: also on "
                    "8 fixed plants drawn from the --validate-range ranges, or the --randomize ranges without them "
                    "(--rig: from the rig file's intervals)")
    tr.add_argument("--validate-range", action="append", dest="validate_ranges", metavar="NAME=LO:HI",
                    help="with --validate-on randomised: draw the validation's plants from this range, apart from "
                    "training's (repeatable; as --randomize)")
    tr.add_argument("--warmup", metavar="WHO",
                    help="what acts during the agent's random_steps: uniform (default: uniformly random actions) "
                    "or a controller (energy-lqr, lqr, pid) with noise: prior data from a classical controller")
    tr.add_argument("--track-guard", dest="track_guard", action=argparse.BooleanOptionalAction, default=None,
                    help="guard the track's ends in training episodes, as a rig's software limit: full force toward "
                    "the centre where the cart could no longer stop (the success check runs without it)")
    tr.add_argument("--policy-guard", dest="policy_guard", action=argparse.BooleanOptionalAction, default=None,
                    help="with --track-guard: the controller is the policy behind the guard, judged and exported with "
                    "it (a rig's software limit; for short rails)")
    tr.add_argument("--past-commands", type=_count, dest="past_commands", metavar="K",
                    help="the agent also observes its own last K commands (default 0); for a plant with "
                    "action_delay, K at least the delay makes the delayed plant Markov")
    tr.add_argument("--config", metavar="FILE.toml", help="any hyperparameter (see a run's config.toml)")
    tr.add_argument("--tensorboard", action="store_true",
                    help="also write each episode's reward, length, Q0, losses, validation score and time as "
                    "TensorBoard event files into the run's folder (tensorboard --logdir DIR; the logs extra)")
    tr.add_argument("--json", action="store_true", help="print the runs' summary as JSON")
    tr.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
    tr.add_argument("--rig", metavar="RIG.toml", help="train for this rig (invpend identify writes the file): its "
                    "plant is the nominal one, and --preset hardware draws each identified parameter from its interval")
    for name, label in IMPROVEMENTS.items():
        tr.add_argument(f"--{name.replace('_', '-')}", dest=name, action=argparse.BooleanOptionalAction,
                        default=None, help=f"switch the {label} on or off (improved DDPG's change; "
                        "the other agents' defaults: see --agent)")
    tr.set_defaults(func=cmd_train)


def _add_reproduce(sub) -> None:
    rep = sub.add_parser("reproduce", help="train both agents over seeds, run every experiment, write the report")
    rep.add_argument("--out", metavar="DIR", default="report", help="default ./report")
    rep.add_argument("--seeds", type=_positive_int, metavar="N",
                     help="seeds per group (default: 20 per fast-preset group, 10 per paper-preset agent; "
                     "3 with --quick)")
    rep.add_argument("--quick", action="store_true", help="fewer seeds and episodes: about 12 minutes on 2 cores")
    rep.add_argument("--workers", type=_positive_int, metavar="N", help="runs at a time (default: one per core)")
    rep.add_argument("--backend", choices=("local", "ray"), default="local", help="local processes (default) or Ray")
    rep.add_argument("--address", metavar="ADDR", help="the Ray cluster (host:port); default: a Ray on this machine")
    rep.add_argument("--publish", metavar="DOCS", type=Path,
                     help="also copy the results page and its figures into the documentation folder DOCS (docs)")
    rep.set_defaults(func=cmd_reproduce)


def _add_sweep(sub) -> None:
    sw = sub.add_parser("sweep", help="train a grid of configurations over seeds, locally or on a Ray cluster")
    sw.add_argument("grid", metavar="GRID.toml", help="a run's config.toml layout plus preset and seeds; lists sweep")
    sw.add_argument("--out", required=True, metavar="DIR", help="runs in DIR/<cell>/seed-N, table in DIR/results.csv")
    sw.add_argument("--workers", type=_positive_int, metavar="N", help="runs at a time (default: one per core)")
    sw.add_argument("--backend", choices=("local", "ray"), default="local", help="local processes (default) or Ray")
    sw.add_argument("--address", metavar="ADDR", help="the Ray cluster (host:port); default: a Ray on this machine")
    sw.set_defaults(func=cmd_sweep)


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


def _facts(args) -> tuple:
    """(the rig's known plant, the names given): ``--rig``'s plant (else the paper's) with ``--set``'s values."""
    base = _rig_plant(args)
    given = tuple(a.split("=", 1)[0].strip() for a in args.set or [])
    if getattr(args, "rig", None):  # a rig file's facts are facts too (its force limit not to be replaced)
        given = (*given, *_rig_file(args).facts)
    return base.with_assignments(args.set or []), given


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
    from rich.table import Table

    rms = result.held_out_rms
    rows_a_step = round(result.step / result.log_period)
    stepped = f", fitted in steps of {result.step * 1000:g} ms (each the mean of {rows_a_step} rows' commands)" \
        if rows_a_step > 1 else ""
    table = Table(title=f"{', '.join(args.log)}: a row every {result.log_period * 1000:g} ms (jitter "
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
    for note in result.notes:
        print(f"note: {note}")
    if limit is not None and gain is None and not result.identified["command_gain"]:
        print(f"note: the force limit, {result.plant.force_limit:.3g} N, is the fitted gain times --command-limit, "
              f"and the log does not pin the gain down: weigh the cart (--set cart_mass=KG) or give --command-gain")
    print(f"wrote {args.out}" + (f" and {args.plot}" if args.plot else ""))
    return 0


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

    guess, given = _facts(args)
    from invpend.identify.log import MAX_PERIOD, MIN_PERIOD

    if not MIN_PERIOD <= guess.control_period <= MAX_PERIOD:  # identify's rule: a signal it could not fit is none
        raise UsageError(f"control_period={guess.control_period:g} s: invpend identify takes logs of "
                         f"{MIN_PERIOD * 1000:g} to {MAX_PERIOD * 1000:g} ms a row, so an excitation plays at one")
    gain, limit = _command_gain_and_limit(args, guess, given)
    if gain is None:
        raise UsageError("a signal in V or duty needs its gain, newtons per unit (a guess will do): --command-gain")
    if limit is not None:
        guess = guess.replace(force_limit=gain * limit)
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


def build_parser() -> argparse.ArgumentParser:
    from invpend import __version__

    parser = _Parser(prog="invpend", description="Inverted-pendulum control with RL and classical controllers.")
    parser.add_argument("--version", action="version", version=f"invpend {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True
    for add in (_add_simulate, _add_train, _add_sweep, _add_reproduce, _add_robustness, _add_export, _add_animate,
                _add_excite, _add_identify, _add_run, _add_emulate):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from invpend.host.interrupts import heard_interrupts

    with heard_interrupts():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        from invpend.host.xla import use_compilation_cache

        use_compilation_cache()
        return args.func(args)
    except InvpendError as e:
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:
        if e.errno not in WRITE_FAILURES:
            raise
        # a write that the checks before the work could not foresee (a full disk, a folder made read-only since)
        where = f" {e.filename}" if e.filename else ""
        print(f"invpend: error: cannot write{where}: {e.strerror}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("invpend: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # Python flushes stdout again at exit; pointing it at /dev/null keeps that from raising a second time
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
