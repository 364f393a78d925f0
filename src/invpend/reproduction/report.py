"""The reproduction's report, rendered: figures (PNG), tables (CSV), ``report.md``, ``report.html`` and the
documentation site's results page.

Every number comes from :mod:`invpend.reproduction.analysis` as a typed cell and becomes text only here; every constant
the prose names (the bootstrap, the recovery band, the validation suite, the balance angle) is read from the
module that defines it. Table (d) and the response figures come from the saved trajectories
(``trajectories/*.csv``), so every number in them can be recomputed from those files. The report explains its
own terms, since it is read without the repository.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from markdown_it import MarkdownIt

from invpend.agents import AGENTS
from invpend.envs.task import BALANCE_ANGLE, SUCCESS_WITHIN, TILT
from invpend.evaluation import metrics
from invpend.evaluation.robustness import MAP_DURATION
from invpend.reproduction import analysis, stats
from invpend.reproduction.analysis import (
    AGREEMENT,
    Claim,
    Column,
    Count,
    Disagreement,
    HeldClaim,
    HoldingVerdict,
    LearningVerdict,
    Ours,
    Table,
    Versus,
)
from invpend.reproduction.plots import (
    plot_overestimation,
    plot_overlay,
    plot_response,
    plot_robustness,
    plot_solved,
    plot_training,
)
from invpend.reproduction.results import EXPERIMENT_DURATION, EXPERIMENTS, ControllerRuns, Summary
from invpend.reproduction.stats import Estimate
from invpend.rig.disturbances import Pulse, pulse_onsets
from invpend.training import validation
from invpend.training.config import TrainConfig
from invpend.training.presets import apply_preset

__all__ = ["RESULTS_PAGE", "build", "results_page", "to_html"]

# --- cells -------------------------------------------------------------------------------------------------


def fmt(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{value:.{digits}g}"


def fmt_range(s: Summary, digits: int = 4) -> str:
    """'median [low–high]', the median alone if all values are equal, '—' if there is none."""
    if not math.isfinite(s.median):
        return "—"
    if s.low == s.high:
        return fmt(s.median, digits)
    return f"{fmt(s.median, digits)} [{fmt(s.low, digits)}–{fmt(s.high, digits)}]"


def estimate(e: Estimate, digits: int = 3) -> str:
    """'value [low–high]' of an estimate."""
    if not math.isfinite(e.value):
        return "—"
    if not (math.isfinite(e.low) and math.isfinite(e.high)):
        return fmt(e.value, digits)
    return f"{fmt(e.value, digits)} [{fmt(e.low, digits)}–{fmt(e.high, digits)}]"


def percent(value) -> str:
    """A fraction as a percentage; an estimate with its interval; a list, each."""
    if isinstance(value, list):
        return " ".join(f"{f:.0%}" for f in value)
    if isinstance(value, Estimate):
        if not math.isfinite(value.value):
            return "—"
        return f"{value.value:.0%} [{value.low:.0%}–{value.high:.0%}]"
    return f"{value:.0%}"


def ours(o: Ours) -> str:
    """Our value beside one of the paper's: the comparable one, then the balance phase's and the seeds."""
    if o.seeds == 0:
        return "—"
    if o.strict is None:
        return f"{fmt_range(o.value)} (met on {o.balanced}/{o.seeds} seeds)"
    measured = "" if o.value.count >= o.seeds else f", a value on {o.value.count}/{o.seeds}"
    return (f"{fmt_range(o.value)} (balance phase: {fmt_range(o.strict)}; "
            f"{o.balanced}/{o.seeds} balanced{measured})")


def sentence(c: Claim) -> str:
    """The sentence a probability of improvement supports: a difference only where its CI excludes 0.5."""
    text = f"P({c.better} {c.what} {c.worse}) = {estimate(c.p, 2)}"
    outcome = c.decision
    if outcome == "unmeasurable":
        return text + ": not measurable here (no values on one side)."
    if outcome == "no interval":
        return text + ": too few seeds for an interval, so no difference is claimed."
    if outcome == "undecided":
        return text + ": the interval includes 0.5, so no difference is claimed."
    winner, loser = c.winner
    return text + f": the interval excludes 0.5, so {winner} {c.what} {loser}."


def cell(value, column: Column, for_csv: bool = False):
    """The text of one cell; in a CSV, plain numbers stay numbers."""
    if column.style == "percent":
        return percent(value)
    if isinstance(value, Count):
        return f"{value.k} of {value.n}" if column.style == "of" else f"{value.k}/{value.n}"
    if isinstance(value, Estimate):
        return estimate(value, column.digits or 3)
    if isinstance(value, Summary):
        return fmt_range(value, column.digits or 4)
    if isinstance(value, Ours):
        return ours(value)
    if isinstance(value, Versus):
        return "—" if value.p is None else f"vs {value.reference}: {estimate(value.p, column.digits or 3)}"
    if isinstance(value, Claim):
        return sentence(value).split(": ", 1)[-1]
    if isinstance(value, str) or for_csv:
        return value
    return fmt(value, column.digits or 4)


def write_csv(path: Path, table: Table) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([c.csv or c.title for c in table.columns])
        for row in table.rows:
            w.writerow([cell(v, c, for_csv=True) for v, c in zip(row, table.columns, strict=True)])


def md_table(table: Table) -> str:
    text = "| " + " | ".join(table.titles) + " |\n| " + " | ".join("---" for _ in table.columns) + " |\n"
    for row in table.rows:
        text += "| " + " | ".join(cell(v, c) for v, c in zip(row, table.columns, strict=True)) + " |\n"
    return text


# --- sentences ---------------------------------------------------------------------------------------------


def learning_line(v: LearningVerdict) -> str:
    name = "the paper's preset" if v.preset == "paper" else "our fast preset"
    (na, nb), (sa, sb) = v.seeds, v.solved
    return (f"With {name} ({na} DDPG and {nb} improved-DDPG seeds, at most {v.budget} episodes), DDPG solved "
            f"{sa}/{na} seeds and improved DDPG {sb}/{nb}. Episodes to success (IQM, 95 % CI; unsolved "
            f"counted at {v.budget}): DDPG {estimate(v.iqm[0])}, improved DDPG {estimate(v.iqm[1])}. "
            + sentence(v.claim))


def holding_line(v: HoldingVerdict) -> str:
    return (f"{v.experiment}, settled max |θ| of the {v.preset}-preset policies ({v.seeds[0]} and {v.seeds[1]} "
            f"seeds; unbalanced ones left out): DDPG {estimate(v.iqm[0])} rad, improved DDPG "
            f"{estimate(v.iqm[1])} rad (IQM). " + sentence(v.claim))


def disagreement_line(d: Disagreement) -> str:
    median = d.ours.value.median
    if not math.isfinite(median):
        return f"{d.agent}, {d.figure}: the paper reports {fmt(d.paper)}; we have no value ({ours(d.ours)})."
    word = "higher" if median > d.paper else "lower"
    return (f"{d.agent}, {d.figure}: ours {fmt(median)} is {word} than the paper's {fmt(d.paper)} "
            f"({d.apart:.0%} apart).")


def held_line(h: HeldClaim) -> str:
    return f"{h.grid} ({h.seeds[0]} and {h.seeds[1]} seeds): " + sentence(h.claim)


def bullets(lines) -> str:
    return "\n".join(f"- {line}" for line in lines) + "\n"


# --- the report --------------------------------------------------------------------------------------------


def build(out: Path, training: dict, ablation: dict, all_runs: list[ControllerRuns], plan, wall_s: float,
          faithful: Sequence[ControllerRuns] = (), robustness: dict | None = None, kept=(), held=None,
          randomised_recipe: str = "", held_agents=None, command: str = "", rig=None) -> dict:
    """Write every figure, table and both reports into ``out``; returns the paths written.

    :param all_runs: every controller in both experiments (the agents with their fast-preset policies)
    :param faithful: the agents with their paper-preset policies (labels 'ddpg', 'improved-ddpg'), which
        table (a) compares with the paper's figures; the fast-preset ones where not given
    :param robustness: grid name -> [(label, :class:`~invpend.evaluation.robustness.Map`)] for the robustness section
    :param kept: per agent, (its runs with the first-success policies, with the kept best ones)
    :param held: grid name -> group (:data:`~invpend.reproduction.analysis.HELD_GROUPS`) -> each seed's held fraction
        of the grid
    :param held_agents: grid name -> agent -> each seed's held fraction of the grid with its kept fast-preset policy
    :param command: the command line that produced it, named on the results page
    :param rig: (grid name -> [(label, Map)], grid name -> group -> each seed's held fraction) on the grids of
        real rigs' effects, for section (k)
    """
    out = Path(out)
    figures, tables_dir = out / "figures", out / "tables"
    for d in (figures, tables_dir, out / "trajectories"):
        d.mkdir(parents=True, exist_ok=True)
    draw_figures(out, training, all_runs, plan)
    result = analysis.analyse(training, ablation, all_runs, plan, faithful, robustness, kept, held, held_agents,
                              rig)
    for table in result.tables.values():
        for t in (table if isinstance(table, tuple) else (table,)):
            write_csv(tables_dir / f"{t.name}.csv", t)
    md = markdown(plan, wall_s, result, all_runs, TrainConfig())
    if robustness:
        md += robustness_section(robustness, figures, result, randomised_recipe)
    if kept:
        md += kept_section(result.tables["i"], plan)
    if "j" in result.tables:
        md += agents_section(result.tables["j"], plan, held_agents)
    if rig:
        md += rig_section(rig[0], result, figures)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(to_html(md))
    (out / RESULTS_PAGE).write_text(results_page(md, plan, command))
    return {"figures": sorted(figures.iterdir()), "tables": sorted(tables_dir.iterdir())}


def draw_figures(out: Path, training: dict, all_runs: list[ControllerRuns], plan) -> None:
    """The training curves (the paper's Figs 7-8), the responses (Figs 9-14) with their trajectories as CSV, the
    overlays, the fraction solved by episode and the overestimation."""
    figures, traj_dir = out / "figures", out / "trajectories"
    defaults = TrainConfig()
    for preset in ("paper", "fast"):
        groups = {agent: training[(agent, preset)] for agent in AGENTS if (agent, preset) in training}
        if groups:
            plot_training(groups, figures / f"training-{preset}.png", f"training, {preset} preset",
                          defaults.paper_threshold, defaults.paper_window)
    for runs in all_runs:
        for exp in EXPERIMENTS:
            traj = runs.shown[exp]
            traj.save_csv(traj_dir / f"{runs.label}-{exp}.csv")
            plot_response(traj, figures / f"response-{runs.label}-{exp}.png",
                          f"{runs.label}, {exp}, from {runs.initial}")
    for exp in EXPERIMENTS:
        plot_overlay({r.label: r.shown[exp] for r in all_runs}, figures / f"overlay-{exp}.png",
                     f"all controllers, {exp}")
    for preset, budget in (("fast", plan.fast_episodes), ("paper", plan.paper_episodes)):
        groups = {agent: training[(agent, preset)] for agent in AGENTS if training.get((agent, preset))}
        if groups:
            plot_solved({a: [r.first_success for r in g.values()] for a, g in groups.items()}, budget,
                        figures / f"solved-{preset}.png", f"fraction of seeds solved by episode k, {preset} preset")
            plot_overestimation(groups, figures / f"overestimation-{preset}.png",
                                f"critic's Q0 at hanging and the true return, {preset} preset")


RESULTS_PAGE = "results.md"
"""The documentation site's results page, written beside ``report.md`` (``invpend reproduce --publish``
copies it and its figures into the site)."""


def results_page(md: str, plan, command: str) -> str:
    """The report as the documentation site's results page: what produced it first (the command, the commit,
    the machine, the seeds), then the report itself under it."""
    from invpend.host import provenance

    facts = provenance.record()
    seeds = (f"{len(plan.seeds)} seeds per fast-preset group, {len(plan.paper_seeds)} per paper-preset agent, "
             f"{len(plan.randomised_seeds)} randomised")
    header = ["# Results\n",
              "This page is written by the program, not by hand: every number and figure below comes from one "
              "run of `invpend reproduce`.\n",
              "| | |\n| --- | --- |",
              f"| command | `{command or 'invpend reproduce'}` |",
              f"| commit | `{provenance.commit()}` |",
              f"| machine | {facts['cpu']} ({facts['platform']}, XLA compiled for {facts['xla_isa']}, "
              f"{facts['cpus']} cores) |",
              f"| software | invpend {facts['invpend']}, Python {facts['python']}, jax {facts['jax']} |",
              f"| seeds | {seeds}{' (a quick run, not the full reproduction)' if plan.quick else ''} |\n"]
    body = md.split("\n", 1)[1] if md.startswith("# ") else md
    return "\n".join(header) + "\n" + body.replace("\n## ", "\n### ").replace("\n# ", "\n## ")


def _suite() -> str:
    """The validation suite in words (:func:`invpend.training.validation.describe`)."""
    return validation.describe(_episode_s())


def _episode_s() -> float:
    return TrainConfig().task.duration


def kept_section(table: Table, plan) -> str:
    every = apply_preset(TrainConfig(), "fast").eval_every
    return "\n".join([
        "\n## (i) The kept policy against the first success\n",
        f"The fast-preset agents score their policy on a validation suite ({_suite()}; no seed shared with the "
        f"experiments) every {every} episodes and after every successful episode, train on until {plan.patience} "
        f"evaluation{'s' if plan.patience != 1 else ''} pass without a better score, and keep the best. Every agent "
        "in this report uses its kept policy; here each seed's kept policy is compared with the same run's policy "
        "at its first success, in the experiments. Lower is better, and a difference is real where the interval "
        "of the per-seed difference excludes 0; a recovery time of 0 means the pulse moved θ no more than the "
        "motion the policy had before it (a jittery policy recovers \"at once\").\n",
        md_table(table),
    ])


def agents_section(tables: tuple[Table, Table], plan, held_agents=None) -> str:
    summary_table, pairs = tables
    held_text = (f" and the fraction of each robustness grid held by each seed's kept policy (the first "
                 f"{len(plan.randomised_seeds)} seeds)" if held_agents else "")
    return "\n".join([
        "\n## (j) Every agent with the fast preset\n",
        f"All agents train with the same preset, networks, minibatch and budget ({plan.fast_episodes} episodes), "
        "each over the same seeds, and keep their best-scored policy. Steps and wall time are counted to the "
        "first success (wall time from the run's start, compilation included). Below, P(A better than B) is the "
        "probability that a run of A beats a run of B, ties counted half, on episodes to success (fewer is "
        f"better), the settled max |θ| in each experiment (smaller is better; seeds that did not balance left "
        f"out){held_text}; a difference is claimed only where the interval excludes 0.5.\n",
        md_table(summary_table),
        "",
        md_table(pairs),
    ])


def _pulse() -> str:
    """The pulse train in words: '1 N from 5 s on'."""
    p = Pulse()
    return f"{p.amplitude:g} N from {p.delay:g} s on"


def robustness_section(maps: dict, figures: Path, result: analysis.Analysis, randomised_recipe: str = "") -> str:
    """Maps of every controller on each grid, the fraction of each grid held, and the randomised agent's
    fractions over seeds beside the nominal one's (Markdown); ``randomised_recipe`` says how that agent was
    trained."""
    images = []
    for grid, entries in maps.items():
        for label, m in entries:
            name = f"robustness-{grid}-{label.split(' ')[0]}.png"
            plot_robustness(m, figures / name)
            images.append(f"![{label}, {grid}](figures/{name})")
    axes = {g: " × ".join(a.name for a in entries[0][1].axes) for g, entries in maps.items()}
    randomised = ""
    if "h2" in result.tables:
        randomised = "\n".join(["\nDomain randomisation, over seeds: improved DDPG trained on the nominal plant and "
                                "with randomisation, each seed's kept policy, and the nominal runs' policies at their "
                                "first success:\n", md_table(result.tables["h2"]),
                                bullets(held_line(h) for h in result.claims["h"])])
    return "\n".join([
        "\n## (h) Robustness: plants that are not the model\n",
        "Every controller keeps its nominal design (or training); only the simulated plant changes: "
        + "; ".join(f"**{g}**: {a}" for g, a in axes.items())
        + f". Held: on the track, |θ| < {BALANCE_ANGLE:g} rad by {SUCCESS_WITHIN:g} s and from then to the end of "
        f"{MAP_DURATION:g} s. Every map excites its controller: each point runs under the disturbance the table "
        f"names (the pulse train: {_pulse()}), and the balance controllers start tilted "
        f"{TILT:g} rad from upright, not exactly upright. Grey in a map: not held. The agents are the "
        "fast-preset policies of their lowest solved seed"
        + (f"; *randomised* was trained with {randomised_recipe}" if randomised_recipe else "") + ".\n",
        md_table(result.tables["h"]),
        randomised,
        "\n\n".join(images) + "\n",
    ])


def rig_section(maps: dict, result: analysis.Analysis, figures: Path) -> str:
    """Section (k): energy-LQR and improved DDPG trained on the nominal plant, with randomisation and with the
    hardware preset, on grids of the effects of real rigs."""
    images, grids = [], []
    for grid, entries in maps.items():
        m0 = entries[0][1]
        grids.append(f"**{grid}**: " + " × ".join(a.name for a in m0.axes)
                     + (f", on a rig with {', '.join(f'{k} = {v:g}' for k, v in m0.base.items())}" if m0.base else ""))
        for label, m in entries:
            name = f"rig-{grid}-{label}.png"
            plot_robustness(m, figures / name)
            images.append(f"![{label}, {grid}](figures/{name})")
    return "\n".join([
        "\n## (k) The effects of real rigs\n",
        f"Each point runs {MAP_DURATION:g} s from hanging under the pulse train, on a plant with the effects of a "
        "real rig: " + "; ".join(grids) + ". Where a point has an encoder, every controller sees the readings and "
        "velocities estimated from them. *hardware* was trained with `--preset hardware` (the swing-up learnt on "
        "the nominal plant, then every effect drawn at once; its last commands observed, validated on drawn plants "
        "after every episode); each seed's kept policy is mapped.\n",
        md_table(result.tables["k"]),
        bullets(held_line(h) for h in result.claims["k"]),
        "\n\n".join(images) + "\n",
    ])


def _terms(defaults: TrainConfig) -> str:
    threshold = f"{defaults.paper_threshold:g}".replace("-", "−")
    return (
        f"\"Episodes to success\" counts training episodes until the first behavioural success: a deterministic "
        f"(no exploration noise, no disturbance) {_episode_s():g} s episode from hanging that stays on the track, "
        f"brings the pole within |θ| < {BALANCE_ANGLE:g} rad by {SUCCESS_WITHIN:g} s and holds it there to the end. "
        f"It is checked after every training episode. The paper's own criterion (an average reward ≥ {threshold}; "
        f"the paper averages over all episodes so far, the MathWorks example over the last {defaults.paper_window}: "
        f"both are reported) also fires on episodes that drive the cart off the track within half a second, a local "
        f"optimum that scores better than hanging, so it is reported beside success, not instead of it.\n"
    )


def _pct(fraction: float) -> str:
    return f"{fraction * 100:g} %"


def _recovery_terms() -> str:
    """How the settled values and the recovery time are measured (section (a))."""
    return (
        f"Each of ours is first the settled value comparable with the paper's (maxima over t ≥ "
        f"{metrics.SETTLED_FROM:g} s, when the pulses start; recovery: from a pulse's onset until θ stays, up to "
        f"the next pulse, within a band about its mean over the {metrics.RESIDUAL_BEFORE:g} s before the pulse: "
        f"the largest of {_pct(metrics.RESIDUAL_BAND)} of the pulse's peak deviation, "
        f"{metrics.RESIDUAL_RMS:g} × the RMS deviation before it, and {metrics.RECOVERY_FLOOR:g} rad; the "
        f"mean over the pulses that settled), then, after \"balance phase:\", the strict value: maxima over the "
        f"whole balance phase, which for a swing-up starts at the catch (the first moment from which |θ| < "
        f"{BALANCE_ANGLE:g} rad holds to the end), and recovery in a {_pct(metrics.RECOVERY_FRACTION)} band.\n"
    )


def _controller_terms() -> str:
    """What table (d)'s recovery columns mean."""
    last = EXPERIMENT_DURATION - float(pulse_onsets(Pulse(), EXPERIMENT_DURATION)[-1])
    first, second = (f"{round(f * 100)}pct" for f in metrics.PEAK_BANDS)
    bands = " or ".join(_pct(f) for f in metrics.PEAK_BANDS)
    return ("From the trajectories in `trajectories/` (for an agent: its first seed that solved). Recovery time: "
            "mean over the pulses that settled (`recovery_settled` of `recovery_pulses`; the last pulse has only "
            f"the {last:g} s to the run's end); a pulse that does not settle before the next one is censored, not "
            f"counted. `recovery_time_{first}` and `_{second}`: the first definitions (|θ| within {bands} of the "
            "pulse's peak), — where any pulse does not settle.\n")


def _substitute_note(substituted: list[str], plan) -> str:
    """Where a quick run's table (a) shows the fast preset's policies (:func:`analysis.table_a_runs`), said so."""
    if not substituted:
        return ""
    names = " and ".join({"ddpg": "DDPG", "improved-ddpg": "improved DDPG"}.get(a, a) for a in substituted)
    return (f"**Quick run: a substitute.** The paper preset balanced none of the {len(plan.paper_seeds)} seeds of "
            f"{names} within {plan.paper_episodes} episodes, so their experiment cells below show the **fast "
            f"preset's** policies instead, for a comparison to read; the training row stays the paper preset's. "
            f"The full run (`invpend reproduce`) shows the paper preset's throughout.\n")


def _header(plan, wall_s, defaults: TrainConfig) -> list[str]:
    quick = " (QUICK RUN: fewer seeds and episodes; not the full reproduction)" if plan.quick else ""
    seeds = f"{len(plan.seeds)} seeds per fast-preset group, {len(plan.paper_seeds)} per paper-preset agent"
    return [
        f"# invpend: reproduction of Hu et al. (2023){quick}\n",
        f"{seeds}; episode budgets: paper preset {plan.paper_episodes}, fast preset {plan.fast_episodes}; "
        f"this invocation took {wall_s / 60:.1f} min (finished training runs in `runs/` are reused, so a re-run is "
        f"faster than the first).\n",
        _terms(defaults),
    ]


def markdown(plan, wall_s, result: analysis.Analysis, all_runs, defaults: TrainConfig) -> str:
    """The report's page: its header, the verdict, the paper's figures and ours, the tables (b) to (g), the
    responses."""
    return "\n".join([*_header(plan, wall_s, defaults), *_verdict(result), *_comparison(plan, result),
                      *_tables(result.tables, defaults), *_responses(all_runs)])


def _verdict(result: analysis.Analysis) -> list[str]:
    lines = [learning_line(v) for v in result.learning] + [holding_line(v) for v in result.holding]
    return [
        "Values are the median over seeds with the range in brackets. The *paper preset* uses the paper's "
        "hyperparameters; the *fast preset* is ours (the value of hanging for ever bootstrapped after leaving the "
        "track, training episodes from random angles, a random warm-up, stronger Gaussian exploration).\n",
        "## Verdict\n",
        f"Computed from {_pct(stats.CONFIDENCE)} confidence intervals over seeds (stratified bootstrap, "
        f"{stats.RESAMPLES} resamples). The probability of improvement P(A needs fewer episodes than B) is the "
        "chance that a run of A beats a run of B, ties counted half; a difference is claimed only where its "
        "interval excludes 0.5. The IQM (interquartile mean) is the mean of the middle half of the seeds.\n",
        bullets(lines),
        "![solved by episode, fast preset](figures/solved-fast.png)\n\n"
        "![solved by episode, paper preset](figures/solved-paper.png)\n",
    ]


def _comparison(plan, result: analysis.Analysis) -> list[str]:
    return [
        "## (a) The paper's figures and ours\n",
        "Experiment metrics for the agents use the paper preset's policies, the faithful reproduction (a seed that "
        "did not swing up counts as not balanced). " + _recovery_terms(),
        _substitute_note(result.substituted, plan),
        md_table(result.tables["a"]),
        f"Where we disagree with the paper (more than {AGREEMENT * 100:g} % apart, or no value):\n",
        (bullets(disagreement_line(d) for d in result.disagreements) if result.disagreements else "- nowhere\n"),
    ]


def _tables(tables: dict, defaults: TrainConfig) -> list[str]:
    return [
        "## (b) Episodes to the paper's criterion, to behavioural success and to a controller\n",
        md_table(tables["b"]),
        f"A controller holds every episode of the validation suite ({_suite()}), scored after every episode whose "
        "success check passed; the runs stop by the paper's comparison (the first success, then the patience), so a "
        "seed that did not reach a controller before it stopped counts as not reached.\n",
        "With the fast preset, training episodes start at rest at a random angle, so their rewards are not those "
        "of episodes from hanging; the success check always starts hanging. Shaded: the range over seeds (a seed "
        "stops at its first success, so later episodes show fewer seeds).\n",
        "![training, paper preset](figures/training-paper.png)\n\n"
        "![training, fast preset](figures/training-fast.png)\n",
        "## (c) Ablation of the improved agent's changes (fast preset)\n",
        md_table(tables["c"]),
        "## (d) All controllers side by side\n",
        _controller_terms(),
        md_table(tables["d"]),
        "## (e) Episodes to success with confidence intervals\n",
        "Unsolved seeds are counted at the episode budget (their true value is larger).\n",
        md_table(tables["e"]),
        "## (f) The agents' settled metrics with confidence intervals\n",
        "Seeds whose policy did not balance have no settled value and are left out (see the seed counts).\n",
        md_table(tables["f"]),
        "## (g) Overestimation: the critic's Q0 against the true return\n",
        f"Every {defaults.true_q0_every} training episodes the deterministic policy runs the full {_episode_s():g} s "
        "episode from hanging; its discounted return (with the value bootstrapped after leaving the track) is "
        "compared with the critic's Q0 at hanging (the smaller twin critic's). The paper's reason for twin critics "
        "is that DDPG's critic overestimates.\n",
        md_table(tables["g"]),
        "![overestimation, fast preset](figures/overestimation-fast.png)\n\n"
        "![overestimation, paper preset](figures/overestimation-paper.png)\n",
    ]


def _responses(all_runs) -> list[str]:
    parts = ["## Responses (x blue, θ red, ẋ yellow, θ̇ purple, as in the paper's Figs 9-14)\n"]
    for exp in EXPERIMENTS:
        parts.append(f"### {exp}\n\n![overlay](figures/overlay-{exp}.png)\n")
        for runs in all_runs:
            parts.append(f"![{runs.label} {exp}](figures/response-{runs.label}-{exp}.png)\n")
    return parts


_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px}"
          "img{max-width:100%}")


def to_html(md: str) -> str:
    """The report as a standalone HTML page (CommonMark with tables, by markdown-it-py)."""
    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(md)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>invpend report</title>"
            f"<style>{_STYLE}</style></head><body>\n{body}</body></html>\n")
