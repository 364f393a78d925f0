"""``invpend train``, ``reproduce`` and ``sweep``: runs of the agents, one, the paper's, many."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from invpend.agents import AGENTS
from invpend.cli.common import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    _count,
    _make_dir,
    _note_unidentified,
    _positive_int,
    _seed_list,
    check_writable,
    console,
)
from invpend.errors import UsageError
from invpend.host.files import check_folder
from invpend.runs.options import TRAIN_OPTIONS


def _train_flags(args) -> dict:
    """Every flag of ``invpend train`` that sets a new run, by its name on the command line: None where not given."""
    return {o.flag_name: getattr(args, o.name) for o in TRAIN_OPTIONS if not o.extends_a_resume}


def _train_target(args):
    """(configuration, seeds or None, run folder, resume?) from the command line."""
    from invpend.runs.folders import new_run_folder, resumed_run
    from invpend.runs.options import run_config

    if args.resume:
        given = [flag for flag, value in _train_flags(args).items() if value is not None]
        cfg, seeds = resumed_run(Path(args.resume), args.max_episodes, given)
        return cfg, seeds, Path(args.resume), True
    if args.seeds and args.seed is not None:
        raise UsageError("give --seed N or --seeds A,B,C, not both")
    cfg = run_config(vars(args))
    return cfg, args.seeds, new_run_folder(Path(args.out or f"runs/{cfg.agent}")), False


def cmd_train(args) -> int:
    from invpend.host.xla import single_threaded

    single_threaded()
    if args.tensorboard:
        from invpend.runs.logs import check_available

        check_available()
    cfg, seeds, out, resume = _train_target(args)  # checked before the trainer (and JAX) is imported
    from invpend.runs.pool import train_seeds
    from invpend.runs.stopping import Diverged, RunStatus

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


_FLAG_VALUES: dict[str, dict[str, Any]] = {
    "count": {"type": _count}, "positive": {"type": _positive_int}, "seeds": {"type": _seed_list},
    "switch": {"action": argparse.BooleanOptionalAction, "default": None}, "ranges": {"action": "append"}, "text": {}}
"""How the parser reads each kind of value of :data:`~invpend.runs.options.TRAIN_OPTIONS`."""


def _add_train(sub) -> None:
    tr = sub.add_parser("train", help="train an agent (DDPG, improved DDPG, TD3, SAC) to swing up and balance")
    for option in TRAIN_OPTIONS:
        choices = {"choices": AGENTS} if option.name == "agent" else {}
        tr.add_argument(option.flag_name, dest=option.name, metavar=option.metavar, help=option.help,
                        **_FLAG_VALUES[option.value], **choices)
    tr.add_argument("--tensorboard", action="store_true",
                    help="also write each episode's reward, length, Q0, losses, validation score and time as "
                    "TensorBoard event files into the run's folder (tensorboard --logdir DIR; the logs extra)")
    tr.add_argument("--json", action="store_true", help="print the runs' summary as JSON")
    tr.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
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
