"""``invpend train``, ``reproduce`` and ``sweep``: runs of the agents, one, the paper's, many."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from invpend.agents import AGENTS, IMPROVEMENTS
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
    _add_plants_flags(tr)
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


def _add_plants_flags(tr) -> None:
    """``train``'s flags on the plants it trains and validates on, its warm-up, its guard and what it observes."""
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
