"""The reproduction's report: figures (PNG), tables (CSV), ``report.md`` and ``report.html``.

Numbers stay numbers (:class:`~invpend.results.Summary`) until a table or a sentence is written.
Table (d) and the response figures come from the saved trajectories (``trajectories/*.csv``), so
every number in them can be recomputed from those files; tables (a) to (c) give medians and ranges
over seeds. The report explains its own terms, since it is read without the repository.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
from markdown_it import MarkdownIt

from invpend.agents import AGENTS
from invpend.evaluation import TABLED
from invpend.plots import (
    plot_overestimation,
    plot_overlay,
    plot_response,
    plot_robustness,
    plot_solved,
    plot_training,
)
from invpend.results import EXPERIMENTS, ControllerRuns, Summary, summary
from invpend.stats import Estimate, censored, interval, probability_of_improvement
from invpend.task import BALANCE_ANGLE, SUCCESS_WITHIN, TILT
from invpend.training import TrainConfig


class PaperFigure(NamedTuple):
    """One of the paper's reported numbers for both agents, and which of our measurements it compares with."""

    label: str
    experiment: str | None  # None: the training figure
    quantity: str | None  # a key of QUANTITIES
    ddpg: float
    improved: float


# The paper's figures (its Figs 7-14 and text). No "|" in labels: it would break the Markdown tables.
PAPER = (
    PaperFigure("training episodes to its criterion", None, None, 235, 145),
    PaperFigure("white noise: max speed (m/s)", "white-noise", "max speed (m/s)", 0.9027, 0.7092),
    PaperFigure("white noise: max angle (rad)", "white-noise", "max angle (rad)", 0.0892, 0.0759),
    PaperFigure("white noise: max angular velocity (rad/s)", "white-noise", "max angular velocity (rad/s)", 0.8386,
                0.7527),
    PaperFigure("pulse: max speed (m/s)", "pulse", "max speed (m/s)", 0.3821, 0.3595),
    PaperFigure("pulse: max angle (rad)", "pulse", "max angle (rad)", 0.04243, 0.02551),
    PaperFigure("pulse: max angular velocity (rad/s)", "pulse", "max angular velocity (rad/s)", 0.2410, 0.2119),
    PaperFigure("pulse: recovery time (s)", "pulse", "recovery time (s)", 1.725, 1.388),
)
# Each quantity is measured two ways (invpend.evaluation): (the settled value, comparable with the paper's;
# the strict one over the whole balance phase). Maxima: over t >= 5 s / from the catch on; recovery: relative
# to the residual motion before each pulse / in a 2 % band of the peak.
QUANTITIES = {
    "max speed (m/s)": ("settled_max_abs_x_dot", "max_abs_x_dot"),
    "max angle (rad)": ("settled_max_abs_theta", "max_abs_theta"),
    "max angular velocity (rad/s)": ("settled_max_abs_theta_dot", "max_abs_theta_dot"),
    "recovery time (s)": ("recovery_time", "recovery_time_2pct"),
}
CONTROLLER_COLUMNS = ("controller", "experiment", "start", *TABLED)
AGREEMENT = 0.25
"""Ours and the paper's agree when within this fraction of the paper's value."""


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


def write_csv(path: Path, header, rows) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow(r)


def episodes_stats(results: dict):
    """Episodes to the first success, to the paper's criterion on its cumulative average (None where never)
    and wall s to success."""
    succ = [r.first_success for r in results.values()]
    paper = [r.first_paper_cumulative for r in results.values()]
    walls = [r.rows[r.first_success - 1]["wall_s"] for r in results.values() if r.first_success]
    return succ, paper, walls


def _est(e: Estimate, digits: int = 3) -> str:
    """'value [low–high]' of an estimate."""
    if not math.isfinite(e.value):
        return "—"
    if not (math.isfinite(e.low) and math.isfinite(e.high)):
        return fmt(e.value, digits)
    return f"{fmt(e.value, digits)} [{fmt(e.low, digits)}–{fmt(e.high, digits)}]"


def _difference(p: Estimate, better: str, worse: str, what: str) -> str:
    """The sentence a probability of improvement supports: a difference only where its CI excludes 0.5."""
    text = f"P({better} {what} {worse}) = {_est(p, 2)}"
    if not math.isfinite(p.value):
        return text + ": not measurable here (no values on one side)."
    if not (math.isfinite(p.low) and math.isfinite(p.high)):
        return text + ": too few seeds for an interval, so no difference is claimed."
    if not p.excludes(0.5):
        return text + ": the interval includes 0.5, so no difference is claimed."
    winner, loser = (better, worse) if p.low > 0.5 else (worse, better)
    return text + f": the interval excludes 0.5, so {winner} {what} {loser}."


def episodes_to_success(results: dict, budget: int) -> list[float]:
    """Each seed's episodes to success, a seed that never solved counted at ``budget``."""
    return censored(episodes_stats(results)[0], budget)


def verdict(training: dict, plan) -> list[str]:
    """Sentences computed from confidence intervals over seeds (95 %, bootstrap): which agent learns faster
    and holds the pole better, claimed only where the interval of the probability of improvement excludes 0.5."""
    lines = []
    for preset, budget in (("fast", plan.fast_episodes), ("paper", plan.paper_episodes)):
        a, b = training.get(("ddpg", preset)), training.get(("improved-ddpg", preset))
        if not a or not b:
            continue
        name = "the paper's preset" if preset == "paper" else "our fast preset"
        ea, eb = episodes_to_success(a, budget), episodes_to_success(b, budget)
        sa, sb = (sum(r.first_success is not None for r in g.values()) for g in (a, b))
        lines.append(
            f"With {name} ({len(a)} DDPG and {len(b)} improved-DDPG seeds, at most {budget} episodes), DDPG solved "
            f"{sa}/{len(a)} seeds and improved DDPG {sb}/{len(b)}. Episodes to success (IQM, 95 % CI; unsolved "
            f"counted at {budget}): DDPG {_est(interval(ea, 'iqm'))}, improved DDPG {_est(interval(eb, 'iqm'))}. "
            + _difference(probability_of_improvement(eb, ea), "improved DDPG", "DDPG", "needs fewer episodes than"))
    return lines


def holding_verdict(all_runs: list[ControllerRuns], preset: str = "fast") -> list[str]:
    """Which agent's policy holds the pole closer to upright under each disturbance (settled max |θ|)."""
    by_label = {r.label: r for r in all_runs}
    if "ddpg" not in by_label or "improved-ddpg" not in by_label:
        return []
    lines = []
    for exp in EXPERIMENTS:
        a = [m["settled_max_abs_theta"] for m in by_label["ddpg"].metrics[exp]]
        b = [m["settled_max_abs_theta"] for m in by_label["improved-ddpg"].metrics[exp]]
        p = probability_of_improvement(b, a)
        lines.append(f"{exp}, settled max |θ| of the {preset}-preset policies ({len(a)} and {len(b)} seeds; "
                     f"unbalanced ones left out): DDPG "
                     f"{_est(interval(a, 'iqm'))} rad, improved DDPG {_est(interval(b, 'iqm'))} rad (IQM). "
                     + _difference(p, "improved DDPG", "DDPG", "holds the pole closer than"))
    return lines


def statistics_rows(training: dict, ablation: dict, plan):
    """Table (e): episodes to success per group, median and IQM with 95 % CIs, and the probability of
    improvement against its reference (DDPG for improved DDPG; the full improved agent for a variant)."""
    rows = []
    for preset, budget in (("fast", plan.fast_episodes), ("paper", plan.paper_episodes)):
        ref = training.get(("ddpg", preset))
        for agent in AGENTS:
            res = training.get((agent, preset))
            if not res:
                continue
            e = episodes_to_success(res, budget)
            p = probability_of_improvement(e, episodes_to_success(ref, budget)) if agent != "ddpg" else None
            rows.append((f"{agent}, {preset} preset", len(res), sum(r.first_success is not None for r in res.values()),
                         _est(interval(e, "median")), _est(interval(e, "iqm")),
                         "—" if p is None else f"vs DDPG: {_est(p, 2)}"))
    full = ablation.get("improved (all three)")
    for variant, (results, _) in ablation.items():
        if variant == "improved (all three)" or not full:
            continue
        e = episodes_to_success(results, plan.fast_episodes)
        p = probability_of_improvement(e, episodes_to_success(full[0], plan.fast_episodes))
        solved = sum(r.first_success is not None for r in results.values())
        rows.append((f"{variant}, fast preset", len(results), solved,
                     _est(interval(e, "median")), _est(interval(e, "iqm")), f"vs all three: {_est(p, 2)}"))
    return rows


SETTLED = ("settled_max_abs_theta", "settled_max_abs_x_dot", "settled_max_abs_theta_dot", "recovery_time")


def settled_rows(all_runs: list[ControllerRuns], preset: str):
    """Table (f): the agents' settled metrics in both experiments, IQM with 95 % CI over seeds."""
    rows = []
    for runs in all_runs:
        if runs.label not in AGENTS:
            continue
        for exp in EXPERIMENTS:
            rows.append((runs.label, preset, exp, len(runs.metrics[exp]),
                         *(_est(interval([m[k] for m in runs.metrics[exp]], "iqm")) for k in SETTLED)))
    return rows


def overestimation_rows(training: dict):
    """Table (g): the critic's Q0 at hanging minus the true discounted return there, averaged over each
    seed's checks, then its mean over seeds with a 95 % CI (positive: overestimation)."""
    rows = []
    for (agent, preset), results in sorted(training.items()):
        per_seed = [float(np.mean(b)) for b in (_biases(r.rows) for r in results.values()) if b]
        rows.append((agent, preset, len(per_seed), _est(interval(per_seed, "mean"), 3)))
    return rows


def _biases(rows) -> list[float]:
    return [r["q0_hanging"] - r["true_q0"] for r in rows if r.get("true_q0") is not None]


class Ours(NamedTuple):
    """Our measurement beside one of the paper's figures, for one agent."""

    value: Summary  # the comparable value: episodes to the paper's criterion, or the settled metric
    strict: Summary | None  # the balance-phase value (None for the training figure)
    balanced: int  # seeds whose policy balanced in the experiment (training figure: seeds that met it)
    seeds: int

    def text(self) -> str:
        if self.seeds == 0:
            return "—"
        if self.strict is None:
            return f"{fmt_range(self.value)} (met on {self.balanced}/{self.seeds} seeds)"
        measured = "" if self.value.count >= self.seeds else f", a value on {self.value.count}/{self.seeds}"
        return (f"{fmt_range(self.value)} (balance phase: {fmt_range(self.strict)}; "
                f"{self.balanced}/{self.seeds} balanced{measured})")


def _ours(figure: PaperFigure, agent: str, training: dict, runs_by_label: dict) -> Ours:
    if figure.experiment is None:
        res = training.get((agent, "paper"))
        vals = episodes_stats(res)[1] if res else []
        return Ours(summary(vals), None, sum(v is not None for v in vals), len(vals))
    runs = runs_by_label.get(agent)
    ms = runs.metrics[figure.experiment] if runs else []
    settled, strict = QUANTITIES[figure.quantity]
    return Ours(summary(m[settled] for m in ms), summary(m[strict] for m in ms), sum(m["balanced"] for m in ms),
                len(ms))


def paper_comparison(training: dict, runs_by_label: dict) -> list[tuple[PaperFigure, Ours, Ours]]:
    """Table (a): each of the paper's figures with ours for DDPG and improved DDPG."""
    return [(f, _ours(f, "ddpg", training, runs_by_label), _ours(f, "improved-ddpg", training, runs_by_label))
            for f in PAPER]


def disagreements(comparison) -> list[str]:
    """Plain sentences where our median disagrees with the paper's (outside ±25 %, or missing)."""
    out = []
    for figure, *ours in comparison:
        for agent, paper_v, mine in zip(("DDPG", "improved DDPG"), (figure.ddpg, figure.improved), ours, strict=False):
            median = mine.value.median
            if not math.isfinite(median):
                out.append(f"{agent}, {figure.label}: the paper reports {fmt(paper_v)}; we have no value "
                           f"({mine.text()}).")
            elif abs(median - paper_v) > AGREEMENT * abs(paper_v):
                word = "higher" if median > paper_v else "lower"
                out.append(f"{agent}, {figure.label}: ours {fmt(median)} is {word} than the paper's {fmt(paper_v)} "
                           f"({abs(median - paper_v) / abs(paper_v):.0%} apart).")
    return out


def controller_rows(all_runs: list[ControllerRuns]):
    """Table (d): the metrics of the trajectory each controller shows (its first seed's run)."""
    rows = []
    for runs in all_runs:
        for exp in EXPERIMENTS:
            m = runs.metrics[exp][0]  # the metrics of runs.shown[exp], computed when it was simulated
            rows.append([runs.label, exp, runs.initial] + [m[k] for k in CONTROLLER_COLUMNS[3:]])
    return rows


def training_rows(training: dict):
    """Table (b): per agent and preset, seeds solved and episodes to success and to the paper's criterion
    on either average."""
    rows = []
    for (agent, preset), results in sorted(training.items()):
        succ, paper, walls = episodes_stats(results)
        window = [r.first_paper for r in results.values()]
        rows.append((agent, preset, len(results), sum(s is not None for s in succ), fmt_range(summary(succ)),
                     sum(p is not None for p in paper), fmt_range(summary(paper)),
                     sum(p is not None for p in window), fmt_range(summary(window)), fmt_range(summary(walls), 3)))
    return rows


def ablation_rows(ablation: dict):
    """Table (c): per variant of improved DDPG, training and the policies' key metrics."""
    rows = []
    for variant, (results, runs) in ablation.items():
        succ, _, walls = episodes_stats(results)
        wn = summary(m["settled_max_abs_theta"] for m in runs.metrics["white-noise"])
        pr = summary(m["recovery_time"] for m in runs.metrics["pulse"])
        bal = sum(m["balanced"] for m in runs.metrics["pulse"])
        rows.append((variant, len(results), sum(s is not None for s in succ), fmt_range(summary(succ)),
                     fmt_range(summary(walls), 3), fmt_range(wn), fmt_range(pr), f"{bal}/{len(runs.metrics['pulse'])}"))
    return rows


TABLE_A = ("figure", "paper DDPG", "ours DDPG", "paper improved DDPG", "ours improved DDPG")
TABLE_B = ("agent", "preset", "seeds", "solved", "episodes to success", "met paper criterion (cumulative)",
           "episodes to it", "met windowed criterion (last 5)", "episodes to it", "wall s to success")
TABLE_E = ("group", "seeds", "solved", "median [95 % CI]", "IQM [95 % CI]", "probability of improvement [95 % CI]")
TABLE_F = ("agent", "preset", "experiment", "seeds", "settled max θ (rad)", "settled max ẋ (m/s)",
           "settled max θ̇ (rad/s)", "recovery s (pulses that settled)")
TABLE_G = ("agent", "preset", "seeds with checks", "mean Q0 − true return [95 % CI]")
TABLE_C = ("variant", "seeds", "solved", "episodes to success", "wall s", "white noise settled max angle (rad)",
           "pulse recovery s", "balanced in pulse")
CSV_C = ("variant (fast preset)", "seeds", "solved", "episodes to success", "wall s",
         "white noise settled max angle rad", "pulse recovery s", "balanced in pulse")


def build(out: Path, training: dict, ablation: dict, all_runs: list[ControllerRuns], plan, wall_s: float,
          faithful: list[ControllerRuns] = (), robustness: dict | None = None, kept=(), held=None,
          randomised_recipe: str = "", held_agents=None, command: str = "", rig=None) -> dict:
    """Write every figure, table and both reports into ``out``; returns the paths written.

    :param all_runs: every controller in both experiments (the agents with their fast-preset policies)
    :param faithful: the agents with their paper-preset policies (labels 'ddpg', 'improved-ddpg'), which
        table (a) compares with the paper's figures; the fast-preset ones where not given
    :param robustness: grid name -> [(label, :class:`~invpend.robustness.Map`)] for the robustness section
    :param kept: per agent, (its runs with the first-success policies, with the kept best ones)
    :param held: grid name -> group (:data:`HELD_GROUPS`) -> each seed's held fraction of the grid
    :param held_agents: grid name -> agent -> each seed's held fraction of the grid with its kept fast-preset policy
    :param command: the command line that produced it, named on the results page
    :param rig: (grid name -> [(label, Map)], grid name -> group -> each seed's held fraction) on the grids of
        real rigs' effects, for section (k)
    """
    out = Path(out)
    figures, tables_dir = out / "figures", out / "tables"
    traj_dir = out / "trajectories"
    for d in (figures, tables_dir, traj_dir):
        d.mkdir(parents=True, exist_ok=True)
    defaults = TrainConfig()

    # Figures 7-8: training curves.
    for preset in ("paper", "fast"):
        groups = {agent: training[(agent, preset)] for agent in AGENTS if (agent, preset) in training}
        if groups:
            plot_training(groups, figures / f"training-{preset}.png", f"training, {preset} preset",
                          defaults.paper_threshold, defaults.paper_window)

    # Figures 9-14 and the overlays; the trajectories as CSV.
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

    comparison = paper_comparison(training, {r.label: r for r in (faithful or all_runs)})
    tables = {
        "a": [(f.label, fmt(f.ddpg), a.text(), fmt(f.improved), b.text()) for f, a, b in comparison],
        "b": training_rows(training), "c": ablation_rows(ablation), "d": controller_rows(all_runs),
        "e": statistics_rows(training, ablation, plan),
        "f": settled_rows(all_runs, "fast") + settled_rows(faithful, "paper"), "g": overestimation_rows(training),
    }
    for key, name, header in (("a", "a_paper_vs_ours", TABLE_A), ("b", "b_episodes_to_solve", TABLE_B),
                              ("c", "c_ablation", CSV_C), ("d", "d_controllers", CONTROLLER_COLUMNS),
                              ("e", "e_statistics", TABLE_E), ("f", "f_settled_intervals", TABLE_F),
                              ("g", "g_overestimation", TABLE_G)):
        write_csv(tables_dir / f"{name}.csv", header, tables[key])
    lines = verdict(training, plan) + holding_verdict(all_runs, "fast") + holding_verdict(list(faithful), "paper")
    md = markdown(plan, wall_s, tables, lines, disagreements(comparison), all_runs, defaults)
    if robustness:
        md += robustness_section(robustness, figures, tables_dir, held, randomised_recipe)
    md += _later_sections(training, all_runs, plan, figures, tables_dir, kept, held_agents, rig)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(to_html(md))
    (out / RESULTS_PAGE).write_text(results_page(md, plan, command))
    return {"figures": sorted(figures.iterdir()), "tables": sorted(tables_dir.iterdir())}


def _later_sections(training, all_runs, plan, figures: Path, tables_dir: Path, kept, held_agents, rig) -> str:
    """Sections (i) to (k): the kept policies, every agent side by side, the effects of real rigs."""
    md = ""
    if kept:
        rows = kept_rows(kept)
        write_csv(tables_dir / "i_kept_vs_first_success.csv", TABLE_I, rows)
        md += kept_section(rows, plan)
    md += agents_section(training, all_runs, plan, tables_dir, held_agents)
    if rig:
        md += rig_section(*rig, figures, tables_dir)
    return md


RESULTS_PAGE = "results.md"
"""The documentation site's results page, written beside ``report.md`` (``invpend reproduce --publish``
copies it and its figures into the site)."""


def results_page(md: str, plan, command: str) -> str:
    """The report as the documentation site's results page: what produced it first (the command, the commit,
    the machine, the seeds), then the report itself under it."""
    from invpend import provenance

    facts = provenance.record()
    seeds = (f"{len(plan.seeds)} seeds per fast-preset group, {len(plan.paper_seeds)} per paper-preset agent, "
             f"{len(plan.randomised_seeds)} randomised")
    header = ["# Results\n",
              "This page is written by the program, not by hand: every number and figure below comes from one "
              "run of `invpend reproduce`.\n",
              "| | |\n| --- | --- |",
              f"| command | `{command or 'invpend reproduce'}` |",
              f"| commit | `{provenance.commit()}` |",
              f"| machine | {facts['cpu']} ({facts['platform']}, XLA compiled for {facts['xla_isa']}) |",
              f"| software | invpend {facts['invpend']}, Python {facts['python']}, jax {facts['jax']} |",
              f"| seeds | {seeds}{' (a quick run, not the full reproduction)' if plan.quick else ''} |\n"]
    body = md.split("\n", 1)[1] if md.startswith("# ") else md
    return "\n".join(header) + "\n" + body.replace("\n## ", "\n### ").replace("\n# ", "\n## ")


TABLE_I = ("agent", "experiment", "metric", "seeds", "first success: median [95% CI]", "kept: median [95% CI]",
           "kept − first, per seed: median [95% CI]", "seeds lower with the kept policy")
KEPT_METRICS = ("settled_max_abs_theta", "settled_max_abs_x_dot", "recovery_time")


def kept_rows(kept) -> list[tuple]:
    """Table (i): each agent's settled metrics with the first-success policy and with the kept best one, paired
    by seed (the same runs)."""
    rows = []
    for first, best in kept:
        seeds = [s for s in first.seeds if s in best.seeds]
        for exp in EXPERIMENTS:
            for key in KEPT_METRICS:
                if key == "recovery_time" and exp != "pulse":
                    continue
                a = [first.metrics[exp][first.seeds.index(s)][key] for s in seeds]
                b = [best.metrics[exp][best.seeds.index(s)][key] for s in seeds]
                diff = [y - x for x, y in zip(a, b, strict=True) if math.isfinite(x) and math.isfinite(y)]
                rows.append((best.label, exp, key, len(seeds), _est(interval(a, "median")), _est(interval(b, "median")),
                             _est(interval(diff, "median")), f"{sum(d < 0 for d in diff)} of {len(diff)}"))
    return rows


def kept_section(rows, plan) -> str:
    return "\n".join([
        "\n## (i) The kept policy against the first success\n",
        "The fast-preset agents score their policy on a validation suite (five 25 s episodes from hanging: no "
        "disturbance, white noise with seeds 1, 2, 3, and the pulse train; no seed shared with the experiments) "
        f"every 5 episodes and at the first success, train on until {plan.patience} "
        f"evaluation{'s' if plan.patience != 1 else ''} pass without a better score, and keep the best. Every agent "
        "in this report uses its kept policy; here each seed's kept policy is compared with the same run's policy "
        "at its first success, in the experiments. Lower is better, and a difference is real where the interval "
        "of the per-seed difference excludes 0; a recovery time of 0 means the pulse moved θ no more than the "
        "motion the policy had before it (a jittery policy recovers \"at once\").\n",
        _md_table(TABLE_I, rows),
    ])


TABLE_J1 = ("agent", "seeds", "solved", "episodes: median [95% CI]", "episodes: IQM [95% CI]",
            "steps to success: median [95% CI]", "wall s to success: median [95% CI]")
TABLE_J2 = ("metric", "A", "B", "P(A better than B) [95% CI]", "verdict")
AGENT_METRICS = (("episodes to success", None, True), ("settled max |θ|, white noise", "white-noise", True),
                 ("settled max |θ|, pulse", "pulse", True))
"""The comparisons of section (j): (name, experiment or None for episodes to success, lower is better)."""


def _agent_values(metric, training: dict, by_label: dict, agent: str, budget: int) -> list[float]:
    _, experiment, _ = metric
    if experiment is None:
        return episodes_to_success(training.get((agent, "fast"), {}), budget)
    runs = by_label.get(agent)
    return [m["settled_max_abs_theta"] for m in runs.metrics[experiment]] if runs else []


def agents_rows(training: dict, all_runs: list[ControllerRuns], plan, held_agents=None):
    """Tables (j): every agent with the fast preset (episodes, steps and wall time to success), and the
    probability that one agent beats another, pair by pair, on episodes to success, the settled max |θ| in each
    experiment and (with ``held_agents``) the held fraction of each robustness grid."""
    names = [a for a in AGENTS if training.get((a, "fast"))]
    summary_rows = []
    for agent in names:
        res = training[(agent, "fast")]
        first = [r.first_success for r in res.values()]
        steps = [r.rows[f - 1]["steps"] for r, f in zip(res.values(), first, strict=True) if f]
        walls = [r.rows[f - 1]["wall_s"] for r, f in zip(res.values(), first, strict=True) if f]
        e = episodes_to_success(res, plan.fast_episodes)
        summary_rows.append((agent, len(res), sum(f is not None for f in first), _est(interval(e, "median")),
                             _est(interval(e, "iqm")), _est(interval(steps, "median")),
                             _est(interval(walls, "median"))))
    by_label = {r.label: r for r in all_runs}
    metrics = [(name, lambda a, m=(name, exp, low): _agent_values(m, training, by_label, a, plan.fast_episodes), low)
               for name, exp, low in AGENT_METRICS]
    for grid, groups in (held_agents or {}).items():
        metrics.append((f"held fraction, {grid}", lambda a, g=groups: g.get(a, []), False))
    pairs = []
    for name, values, lower in metrics:
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                p = probability_of_improvement(values(a), values(b), lower_is_better=lower)
                what = "is better on this metric than"
                pairs.append((name, a, b, _est(p, 2), _difference(p, a, b, what).split(": ", 1)[-1]))
    return summary_rows, pairs


def agents_section(training: dict, all_runs: list[ControllerRuns], plan, tables_dir: Path, held_agents=None) -> str:
    summary_rows, pairs = agents_rows(training, all_runs, plan, held_agents)
    if not summary_rows:
        return ""
    write_csv(tables_dir / "j_agents.csv", TABLE_J1, summary_rows)
    write_csv(tables_dir / "j_agents_pairs.csv", TABLE_J2, pairs)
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
        _md_table(TABLE_J1, summary_rows),
        "",
        _md_table(TABLE_J2, pairs),
    ])


def robustness_section(maps: dict, figures: Path, tables_dir: Path, held: dict | None = None,
                       randomised_recipe: str = "") -> str:
    """Maps of every controller on each grid, the fraction of each grid held, and the randomised agent's
    fractions over seeds beside the nominal one's (Markdown); ``randomised_recipe`` says how that agent was
    trained."""
    rows, images = [], []
    for grid, entries in maps.items():
        for label, m in entries:
            name = f"robustness-{grid}-{label.split(' ')[0]}.png"
            plot_robustness(m, figures / name)
            images.append(f"![{label}, {grid}](figures/{name})")
            rows.append((grid, label, m.initial, m.scenario, len(m.points), f"{m.held_fraction:.0%}"))
    header = ("grid", "controller", "start", "disturbance", "points", "held")
    write_csv(tables_dir / "h_robustness.csv", header, rows)
    axes = {g: " × ".join(a.name for a in entries[0][1].axes) for g, entries in maps.items()}
    return "\n".join([
        "\n## (h) Robustness: plants that are not the model\n",
        "Every controller keeps its nominal design (or training); only the simulated plant changes: "
        + "; ".join(f"**{g}**: {a}" for g, a in axes.items())
        + f". Held: on the track, |θ| < {BALANCE_ANGLE:g} rad by {SUCCESS_WITHIN:g} s and from then to the end of "
        "10 s. Every map excites its controller: each point runs under the disturbance the table names (the "
        "pulse train: 1 N from 5 s on), and the balance controllers start tilted "
        f"{TILT:g} rad from upright, not exactly upright. Grey in a map: not held. The agents are the "
        "fast-preset policies of their lowest solved seed"
        + (f"; *randomised* was trained with {randomised_recipe}" if randomised_recipe else "") + ".\n",
        _md_table(header, rows),
        randomised_section(held, tables_dir) if held else "",
        "\n\n".join(images) + "\n",
    ])


TABLE_K = ("grid", "controller", "seeds", "held: median [95% CI]", "each seed")
RIG_GROUP = "hardware (kept)"
"""The group of section (k) compared with the others: improved DDPG trained with ``--preset hardware``."""


def rig_section(maps: dict, held: dict, figures: Path, tables_dir: Path) -> str:
    """Section (k): energy-LQR and improved DDPG trained on the nominal plant, with randomisation and with the
    hardware preset, on grids of the effects of real rigs; held fractions over seeds, and whether the
    hardware agent holds more than the others."""
    rows, lines, images, grids = [], [], [], []
    for grid, entries in maps.items():
        m0 = entries[0][1]
        grids.append(f"**{grid}**: " + " × ".join(a.name for a in m0.axes)
                     + (f", on a rig with {', '.join(f'{k} = {v:g}' for k, v in m0.base.items())}" if m0.base else ""))
        for label, m in entries:
            name = f"rig-{grid}-{label}.png"
            plot_robustness(m, figures / name)
            images.append(f"![{label}, {grid}](figures/{name})")
            if label == "energy-lqr":
                rows.append((grid, "energy-LQR", 1, f"{m.held_fraction:.0%}", f"{m.held_fraction:.0%}"))
        groups = held.get(grid, {})
        rows += [_held_row(grid, f"improved DDPG, {group}", fractions) for group, fractions in groups.items()]
        lines += [_holds_more(grid, groups, RIG_GROUP, other) for other in groups if other != RIG_GROUP]
    write_csv(tables_dir / "k_rig.csv", TABLE_K, rows)
    return "\n".join([
        "\n## (k) The effects of real rigs\n",
        "Each point runs 10 s from hanging under the pulse train, on a plant with the effects of a real rig: "
        + "; ".join(grids) + ". Where a point has an encoder, every controller sees the readings and velocities "
        "estimated from them. *hardware* was trained with `--preset hardware` (every effect drawn at once, "
        "its last commands observed, validated on drawn plants); each seed's kept policy is mapped.\n",
        _md_table(TABLE_K, rows),
        "\n".join(f"- {line}" for line in lines) + "\n",
        "\n\n".join(images) + "\n",
    ])


TABLE_H2 = ("grid", "improved DDPG", "seeds", "held: median [95% CI]", "each seed")
HELD_GROUPS = ("nominal (first success)", "nominal (kept)", "randomised (kept)")
"""The groups of seeds whose held fractions section (h) compares, in the order of its table."""


def _percent(e: Estimate) -> str:
    if not math.isfinite(e.value):
        return "—"
    return f"{e.value:.0%} [{e.low:.0%}–{e.high:.0%}]"


def _held_row(grid: str, label: str, fractions: list[float]) -> tuple:
    """One row of a held-fractions table: grid, who, seeds, the median with its interval, each seed's."""
    return (grid, label, len(fractions), _percent(interval(fractions, "median")),
            " ".join(f"{f:.0%}" for f in fractions))


def _holds_more(grid: str, groups: dict, better: str, worse: str) -> str:
    """The sentence on whether group ``better`` holds more of ``grid`` than ``worse``, over their seeds."""
    p = probability_of_improvement(groups[better], groups[worse], lower_is_better=False)
    seeds = f"{len(groups[better])} and {len(groups[worse])} seeds"
    return f"{grid} ({seeds}): " + _difference(p, better, worse, "holds more of the grid than")


def randomised_section(held: dict, tables_dir: Path) -> str:
    """The held fractions of improved DDPG trained with and without domain randomisation, and of the nominal
    runs' first-success policies, over seeds."""
    rows, lines = [], []
    for grid, groups in held.items():
        rows += [_held_row(grid, group, fractions) for group, fractions in groups.items()]
        first_success, kept, randomised = HELD_GROUPS
        pairs = ((randomised, kept), (kept, first_success))
        lines += [_holds_more(grid, groups, better, worse) for better, worse in pairs]
    write_csv(tables_dir / "h_randomised.csv", TABLE_H2, rows)
    return "\n".join(["\nDomain randomisation, over seeds: improved DDPG trained on the nominal plant and with "
                      "randomisation, each seed's kept policy, and the nominal runs' policies at their first "
                      "success:\n", _md_table(TABLE_H2, rows),
                      "\n".join(f"- {line}" for line in lines) + "\n"])


def _md_table(header, rows) -> str:
    text = "| " + " | ".join(header) + " |\n| " + " | ".join("---" for _ in header) + " |\n"
    for r in rows:
        text += "| " + " | ".join(fmt(v) if not isinstance(v, str) else v for v in r) + " |\n"
    return text


def _terms(defaults: TrainConfig) -> str:
    threshold = f"{defaults.paper_threshold:g}".replace("-", "−")
    return (
        f"\"Episodes to success\" counts training episodes until the first behavioural success: a deterministic "
        f"(no exploration noise, no disturbance) 25 s episode from hanging that stays on the track, brings the pole "
        f"within |θ| < {BALANCE_ANGLE:g} rad by {SUCCESS_WITHIN:g} s and holds it there to the end. It is checked "
        f"after every training episode. The paper's own criterion (an average reward ≥ {threshold}; the paper "
        f"averages over all episodes so far, the MathWorks example over the last {defaults.paper_window}: both are "
        f"reported) also fires on episodes that drive the cart off the track within half a second, a local optimum "
        f"that scores better than hanging, so it is reported beside success, not instead of it.\n"
    )


def markdown(plan, wall_s, tables: dict, verdict_lines, differ, all_runs, defaults: TrainConfig) -> str:
    quick = " (QUICK RUN: fewer seeds and episodes; not the full reproduction)" if plan.quick else ""
    seeds = f"{len(plan.seeds)} seeds per fast-preset group, {len(plan.paper_seeds)} per paper-preset agent"
    parts = [
        f"# invpend: reproduction of Hu et al. (2023){quick}\n",
        f"{seeds}; episode budgets: paper preset {plan.paper_episodes}, fast preset {plan.fast_episodes}; "
        f"this invocation took {wall_s / 60:.1f} min (finished training runs in `runs/` are reused, so a re-run is "
        f"faster than the first).\n",
        _terms(defaults),
        "Values are the median over seeds with the range in brackets. The *paper preset* uses the paper's "
        "hyperparameters; the *fast preset* is ours (the value of hanging for ever bootstrapped after leaving the "
        "track, training episodes from random angles, a random warm-up, stronger Gaussian exploration).\n",
        "## Verdict\n",
        "Computed from 95 % confidence intervals over seeds (stratified bootstrap, 2000 resamples). The "
        "probability of improvement P(A needs fewer episodes than B) is the chance that a run of A beats a run "
        "of B, ties counted half; a difference is claimed only where its interval excludes 0.5. The IQM "
        "(interquartile mean) is the mean of the middle half of the seeds.\n",
        "\n".join(f"- {line}" for line in verdict_lines) + "\n",
        "![solved by episode, fast preset](figures/solved-fast.png)\n\n"
        "![solved by episode, paper preset](figures/solved-paper.png)\n",
        "## (a) The paper's figures and ours\n",
        "Experiment metrics for the agents use the paper preset's policies, the faithful reproduction (a seed that "
        "did not swing up counts as not balanced). Each of ours is first the settled value comparable with the "
        "paper's (maxima over t ≥ 5 s, when the pulses start; recovery: from a pulse's onset until θ stays, up to "
        "the next pulse, within a band about its mean over the 0.5 s before the pulse: the largest of 10 % of the "
        "pulse's peak deviation, 3 × the RMS deviation before it, and 1e-3 rad; the mean over the pulses that "
        "settled), then, after \"balance phase:\", the strict value: maxima over the whole balance phase, which for a "
        f"swing-up starts at the catch (the first moment from which |θ| < {BALANCE_ANGLE:g} rad holds to the end), "
        "and recovery in a 2 % band.\n",
        _md_table(TABLE_A, tables["a"]),
        f"Where we disagree with the paper (more than {AGREEMENT * 100:g} % apart, or no value):\n",
        ("\n".join(f"- {d}" for d in differ) if differ else "- nowhere") + "\n",
        "## (b) Episodes to the paper's criterion and to behavioural success\n",
        _md_table(TABLE_B, tables["b"]),
        "With the fast preset, training episodes start at rest at a random angle, so their rewards are not those "
        "of episodes from hanging; the success check always starts hanging. Shaded: the range over seeds (a seed "
        "stops at its first success, so later episodes show fewer seeds).\n",
        "![training, paper preset](figures/training-paper.png)\n\n"
        "![training, fast preset](figures/training-fast.png)\n",
        "## (c) Ablation of the improved agent's changes (fast preset)\n",
        _md_table(TABLE_C, tables["c"]),
        "## (d) All controllers side by side\n",
        "From the trajectories in `trajectories/` (for an agent: its first seed that solved). Recovery time: "
        "mean over the pulses that settled (`recovery_settled` of `recovery_pulses`; the last pulse has only "
        "the 1 s to the run's end); a pulse that does not settle before the next one is censored, not counted. "
        "`recovery_time_2pct` and `_10pct`: the first definitions (|θ| within 2 % or 10 % of the pulse's peak), "
        "— where any pulse does not settle.\n",
        _md_table(CONTROLLER_COLUMNS, tables["d"]),
        "## (e) Episodes to success with confidence intervals\n",
        "Unsolved seeds are counted at the episode budget (their true value is larger).\n",
        _md_table(TABLE_E, tables["e"]),
        "## (f) The agents' settled metrics with confidence intervals\n",
        "Seeds whose policy did not balance have no settled value and are left out (see the seed counts).\n",
        _md_table(TABLE_F, tables["f"]),
        "## (g) Overestimation: the critic's Q0 against the true return\n",
        f"Every {defaults.true_q0_every} training episodes the deterministic policy runs the full 25 s episode "
        "from hanging; its discounted return (with the value bootstrapped after leaving the track) is compared "
        "with the critic's Q0 at hanging (the smaller twin critic's). The paper's reason for twin critics is "
        "that DDPG's critic overestimates.\n",
        _md_table(TABLE_G, tables["g"]),
        "![overestimation, fast preset](figures/overestimation-fast.png)\n\n"
        "![overestimation, paper preset](figures/overestimation-paper.png)\n",
        "## Responses (x blue, θ red, ẋ yellow, θ̇ purple, as in the paper's Figs 9-14)\n",
    ]
    for exp in EXPERIMENTS:
        parts.append(f"### {exp}\n\n![overlay](figures/overlay-{exp}.png)\n")
        for runs in all_runs:
            parts.append(f"![{runs.label} {exp}](figures/response-{runs.label}-{exp}.png)\n")
    return "\n".join(parts)


_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px}"
          "img{max-width:100%}")


def to_html(md: str) -> str:
    """The report as a standalone HTML page (CommonMark with tables, by markdown-it-py)."""
    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(md)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>invpend report</title>"
            f"<style>{_STYLE}</style></head><body>\n{body}</body></html>\n")
