"""The ``invpend`` command. It parses and validates, calls one layer, and turns bad input into a
one-line error on stderr with exit code 2."""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path

EXIT_USAGE = 2
CONTROLLERS = ("pid", "lqr", "energy-lqr", "open-loop")


class UsageError(Exception):
    """Bad input from the user: reported as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse prints usage over several lines; we want one line
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _controller_name(text: str) -> str:
    if text in CONTROLLERS or text.startswith("policy:"):
        return text
    raise argparse.ArgumentTypeError(
        f"unknown controller {text!r}; choose from {', '.join(CONTROLLERS)} or policy:DIR"
    )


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


def read_forces(path: str):
    """The ``force`` column of a CSV file, one row per 20 ms step, as a float array."""
    import numpy as np

    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or "force" not in [n.strip() for n in reader.fieldnames]:
                raise UsageError(f"forces file {path} has no 'force' column")
            key = next(n for n in reader.fieldnames if n.strip() == "force")
            values = []
            for line, row in enumerate(reader, start=2):
                raw = (row.get(key) or "").strip()
                try:
                    v = float(raw)
                except ValueError:
                    raise UsageError(f"forces file {path} line {line}: {raw!r} is not a number") from None
                if not math.isfinite(v):
                    raise UsageError(f"forces file {path} line {line}: force must be finite, got {raw}")
                values.append(v)
    except FileNotFoundError:
        raise UsageError(f"forces file {path} does not exist") from None
    except IsADirectoryError:
        raise UsageError(f"forces file {path} is a directory") from None
    except UnicodeDecodeError:
        raise UsageError(f"forces file {path} is not a text CSV file") from None
    except csv.Error as e:
        raise UsageError(f"forces file {path} is malformed: {e}") from None
    if not values:
        raise UsageError(f"forces file {path} has no rows")
    return np.asarray(values)


def _make_controller(name: str, params, forces):
    from invpend.controllers import LQR, DualLoopPID, EnergySwingUp, OpenLoop

    if name == "pid":
        return DualLoopPID(force_limit=params.force_limit)
    if name == "lqr":
        return LQR(params)
    if name == "energy-lqr":
        return EnergySwingUp(params)
    if name == "open-loop":
        return OpenLoop(forces)
    if name.startswith("policy:"):
        from invpend.controllers.policy import load_policy_controller

        return load_policy_controller(name.split(":", 1)[1], params)
    raise UsageError(f"unknown controller {name!r}")


def _print_metrics(title: str, m: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in m.items():
        if isinstance(value, float):
            text = "—" if math.isnan(value) else f"{value:.4g}"
        elif isinstance(value, list):
            text = ", ".join("—" if math.isnan(v) else f"{v:.3g}" for v in value) or "—"
        else:
            text = str(value)
        table.add_row(key, text)
    Console().print(table)


def cmd_simulate(args) -> int:
    from invpend.disturbances import scenario
    from invpend.params import PlantParams
    from invpend.task import initial_state

    params = PlantParams().with_assignments(args.set or [])
    if args.controller == "open-loop" and args.forces is None:
        raise UsageError("--controller open-loop needs --forces FILE")
    if args.forces is not None and args.controller != "open-loop":
        raise UsageError("--forces goes with --controller open-loop")
    check_writable(args.out, "trajectory")
    check_writable(args.plot, "plot")
    forces = read_forces(args.forces) if args.forces else None
    duration = args.duration
    if duration is None:
        duration = len(forces) * 0.02 if forces is not None else 10.0
    initial = args.initial or ("upright" if args.controller in ("pid", "lqr") else "hanging")
    controller = _make_controller(args.controller, params, forces)

    from invpend.evaluation import metrics, simulate

    traj = simulate(controller, params, scenario(args.scenario, args.seed), initial_state(initial), duration)
    m = metrics(traj)
    if args.out:
        traj.save_csv(args.out)
    if args.plot:
        from invpend.plots import plot_response

        plot_response(traj, args.plot, f"{args.controller}, {args.scenario}, from {initial}")
    if args.json:
        record = {"controller": args.controller, "scenario": args.scenario, "initial": initial, "duration": duration, **m}
        print(json.dumps(_json_safe(record)))
    else:
        _print_metrics(f"{args.controller} · {args.scenario} · from {initial} · {duration:g} s", m)
    return 0


def _json_safe(value):
    """NaN has no JSON spelling: it becomes null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def _seed_list(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"expected distinct seeds >= 0, got {text!r}")
    return seeds


def _positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


EXIT_DIVERGED = 3
ABLATION = {"twin_critics": "twin critics", "target_smoothing": "target-policy smoothing", "small_pool": "small pool"}


def _train_config(args):
    """The resolved configuration: defaults, then --config, then the command line."""
    from invpend.agents.ddpg import AgentConfig
    from invpend.config import load_toml
    from invpend.training import TrainConfig

    from invpend.presets import apply_preset

    cfg = TrainConfig(agent=args.agent, agent_config=AgentConfig.for_agent(args.agent))
    cfg = apply_preset(cfg, args.preset)
    if args.config:
        cfg = load_toml(args.config, cfg)
    top = {}
    for name in ("max_episodes", "checkpoint_every", "stop"):
        if getattr(args, name) is not None:
            top[name] = getattr(args, name)
    switches = {k: getattr(args, k) for k in ABLATION if getattr(args, k) is not None}
    if switches:
        cfg = cfg.replace(agent_config=cfg.agent_config.replace(**switches))
    return cfg.replace(**top)


def _single_threaded_xla() -> None:
    """Training runs one XLA thread per process (seeds run as processes, one per core)."""
    from invpend.runner import SINGLE_THREAD_XLA

    os.environ.setdefault("XLA_FLAGS", SINGLE_THREAD_XLA)


def cmd_train(args) -> int:
    _single_threaded_xla()
    from invpend.checkpoint import CheckpointError
    from invpend.runner import Diverged, load_run_config, train_seeds

    if args.resume:
        if args.config or args.out:
            raise UsageError("--resume DIR continues the run in DIR with its own config.toml; drop --config and --out")
        out = Path(args.resume)
        if not out.is_dir():
            raise UsageError(f"--resume {out}: no such run folder")
        seed_dirs = sorted(p for p in out.glob("seed-*") if p.is_dir())
        if seed_dirs:
            cfg = load_run_config(seed_dirs[0])
            seeds = [int(p.name.split("-", 1)[1]) for p in seed_dirs]
        else:
            cfg = load_run_config(out)
            seeds = None
    else:
        cfg = _train_config(args)
        if args.seeds and args.seed is not None:
            raise UsageError("give --seed N or --seeds A,B,C, not both")
        seeds = args.seeds
        if args.seed is not None:
            cfg = cfg.replace(seed=args.seed)
        out = Path(args.out or f"runs/{cfg.agent}")
        if out.exists() and any(out.iterdir()):
            raise UsageError(f"{out} is not empty: use --resume {out} to continue it, or another --out")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UsageError(f"cannot create {out}: {e.strerror}") from None
    try:
        if seeds:
            from rich.console import Console

            console = Console(stderr=True)
            console.print(f"training {cfg.agent} on seeds {', '.join(map(str, seeds))} into {out}/seed-N")
            results = train_seeds(cfg, seeds, out, resume=bool(args.resume),
                                  on_progress=lambda s, how: console.print(f"  seed {s}: stopped by {how}"))
            _print_summary(results)
        else:
            result = _train_with_bar(cfg, out, bool(args.resume))
            _print_summary({cfg.seed: result})
            if result.stopped_by == "interrupted":
                return 130
    except Diverged as e:
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    except CheckpointError as e:
        raise UsageError(str(e)) from None
    return 0


def _train_with_bar(cfg, out, resume):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from invpend.runner import train

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[info]}"), transient=False) as bar:
        task = bar.add_task(f"{cfg.agent} seed {cfg.seed}", total=cfg.max_episodes, info="")

        def on_episode(row):
            bar.update(task, completed=row["episode"], info=(
                f"reward {row['reward']:9.1f}  avg {row['avg_reward']:9.1f}  "
                f"success {'yes' if row['success'] else 'no'}"))

        return train(cfg, out, resume=resume, on_episode=on_episode)


def _print_summary(results: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="training")
    for col in ("seed", "episodes", "paper criterion first met", "first behavioural success", "stopped by", "wall s", "folder"):
        table.add_column(col)
    for seed, r in results.items():
        wall = r.rows[-1]["wall_s"] if r.rows else 0.0
        table.add_row(str(seed), str(len(r.rows)), str(r.first_paper or "—"), str(r.first_success or "—"),
                      r.stopped_by, f"{wall:.1f}", str(r.out))
    Console().print(table)


def cmd_reproduce(args) -> int:
    _single_threaded_xla()
    from invpend.experiments import Plan, reproduce

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create {out}: {e.strerror}") from None
    check_writable(str(out / "report.md"), "report")
    if args.quick:
        plan = Plan.quick_plan(args.seeds or 2)
    else:
        plan = Plan.full(args.seeds or 5)
    from invpend.runner import Diverged

    try:
        reproduce(out, plan, log=lambda text: print(text, file=sys.stderr, flush=True))
    except Diverged as e:
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def cmd_animate(args) -> int:
    from invpend.disturbances import scenario
    from invpend.env import draw_cart_pole
    from invpend.evaluation import simulate
    from invpend.params import PlantParams
    from invpend.task import initial_state

    if not args.out.lower().endswith(".gif"):
        raise UsageError(f"--out must name a .gif file, got {args.out!r}")
    check_writable(args.out, "animation")
    params = PlantParams().with_assignments(args.set or [])
    initial = args.initial or ("upright" if args.controller in ("pid", "lqr") else "hanging")
    if args.controller == "open-loop":
        raise UsageError("animate takes a feedback controller: pid, lqr, energy-lqr or policy:DIR")
    controller = _make_controller(args.controller, params, None)
    traj = simulate(controller, params, scenario(args.scenario, args.seed), initial_state(initial), args.duration)
    from PIL import Image, ImageDraw

    every = max(1, int(round(1 / (0.02 * args.fps))))
    frames = []
    for k in range(0, len(traj.t), every):
        img = Image.fromarray(draw_cart_pole(traj.states[k], params))
        ImageDraw.Draw(img).text((10, 10), f"{args.controller}  {args.scenario}  t = {traj.t[k]:5.2f} s  "
                                           f"F = {0 if k >= len(traj.force) - 1 else traj.force[k]:+6.2f} N",
                                 fill=(0, 0, 0))
        frames.append(img.convert("P", palette=Image.ADAPTIVE))
    frames[0].save(args.out, save_all=True, append_images=frames[1:], duration=int(1000 / args.fps), loop=0)
    print(f"wrote {args.out}: {len(frames)} frames, {traj.t[-1]:g} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from invpend.disturbances import PAPER_NOISE_SEED, SCENARIOS

    parser = _Parser(prog="invpend", description="Inverted-pendulum control with RL and classical controllers.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True

    sim = sub.add_parser("simulate", help="run one controller on the plant and report the paper's metrics")
    sim.add_argument("--controller", type=_controller_name, default="energy-lqr",
                     help=f"{', '.join(CONTROLLERS)} or policy:DIR (a trained actor); default energy-lqr")
    sim.add_argument("--forces", metavar="FILE", help="open loop: CSV with a 'force' column, one row per 20 ms step")
    sim.add_argument("--scenario", choices=SCENARIOS, default="none", help="disturbance (default none)")
    sim.add_argument("--seed", type=_int, default=PAPER_NOISE_SEED, help="the disturbance's seed (default 23341)")
    sim.add_argument("--initial", choices=("hanging", "upright"),
                     help="starting state (default: upright for pid and lqr, hanging otherwise)")
    sim.add_argument("--duration", type=_positive_float, metavar="SECONDS",
                     help="length of the run (default 10 s; open loop: the forces file's length)")
    sim.add_argument("--set", action="append", metavar="NAME=VALUE", help="a plant parameter (repeatable)")
    sim.add_argument("--out", metavar="traj.csv", help="write the trajectory as CSV")
    sim.add_argument("--plot", metavar="traj.png", help="draw x, θ, ẋ, θ̇ against time")
    sim.add_argument("--json", action="store_true", help="print the metrics as JSON")
    sim.set_defaults(func=cmd_simulate)

    from invpend.agents.ddpg import AGENTS
    from invpend.presets import PRESETS
    from invpend.training import STOP_RULES

    tr = sub.add_parser("train", help="train DDPG or improved DDPG to swing up and balance")
    tr.add_argument("--agent", choices=AGENTS, default="improved-ddpg", help="default improved-ddpg")
    tr.add_argument("--preset", choices=PRESETS, default="paper",
                    help="paper (default): the paper's hyperparameters; fast: ours, solves in tens of episodes")
    tr.add_argument("--seed", type=_int, help="one seed (default 0)")
    tr.add_argument("--seeds", type=_seed_list, metavar="A,B,C", help="several seeds, in parallel, into DIR/seed-N")
    tr.add_argument("--out", metavar="DIR", help="run folder (default runs/AGENT); must be new or empty")
    tr.add_argument("--max-episodes", type=_positive_int, dest="max_episodes", help="default 500")
    tr.add_argument("--stop", choices=STOP_RULES, help="success (default): first behavioural success; "
                    "paper: the paper's average-reward criterion; none: all episodes")
    tr.add_argument("--checkpoint-every", type=_positive_int, dest="checkpoint_every", metavar="K", help="default 10")
    tr.add_argument("--config", metavar="FILE.toml", help="any hyperparameter (see a run's config.toml)")
    tr.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
    for name, label in ABLATION.items():
        tr.add_argument(f"--{name.replace('_', '-')}", dest=name, action=argparse.BooleanOptionalAction,
                        default=None, help=f"switch the improved agent's {label} on or off")
    tr.set_defaults(func=cmd_train)

    rep = sub.add_parser("reproduce", help="train both agents over seeds, run every experiment, write the report")
    rep.add_argument("--out", metavar="DIR", default="report", help="default ./report")
    rep.add_argument("--seeds", type=_positive_int, metavar="N", help="seeds per agent (default 5; 2 with --quick)")
    rep.add_argument("--quick", action="store_true", help="fewer seeds and episodes: about 5-10 minutes on 2 cores")
    rep.set_defaults(func=cmd_reproduce)

    an = sub.add_parser("animate", help="draw the cart and pole over an experiment as a GIF")
    an.add_argument("--controller", type=_controller_name, default="energy-lqr")
    an.add_argument("--scenario", choices=SCENARIOS, default="none")
    an.add_argument("--seed", type=_int, default=PAPER_NOISE_SEED)
    an.add_argument("--initial", choices=("hanging", "upright"))
    an.add_argument("--duration", type=_positive_float, default=10.0, metavar="SECONDS")
    an.add_argument("--fps", type=_positive_int, default=25)
    an.add_argument("--set", action="append", metavar="NAME=VALUE")
    an.add_argument("--out", required=True, metavar="pend.gif")
    an.set_defaults(func=cmd_animate)
    return parser


def main(argv: list[str] | None = None) -> int:
    from invpend.params import ParameterError

    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except (UsageError, ParameterError, ValueError) as e:  # ConfigError, CheckpointError, PolicyError too
        print(f"invpend: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:
        print(f"invpend: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("invpend: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
