"""The reproduction's numbers: every table of the report as a typed :class:`Table`, and every verdict as a
typed claim, computed from the training results and the experiments and written by nobody here.

A cell holds what was measured: a count, a float, a :class:`~invpend.reproduction.results.Summary` (median and range
over seeds), a :class:`~invpend.reproduction.stats.Estimate` (a statistic with its 95 % interval), a :class:`Claim` (a
probability of improvement and what it supports). :mod:`invpend.reproduction.report` renders them (Markdown, HTML, CSV);
how many digits a column shows is part of its :class:`Column`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from invpend.agents import AGENTS
from invpend.evaluation.metrics import TABLED
from invpend.reproduction.results import EXPERIMENTS, ControllerRuns, Summary, summary
from invpend.reproduction.stats import Estimate, censored, interval, probability_of_improvement
from invpend.training.config import TrainConfig


@dataclass(frozen=True)
class Column:
    """One column of a table: its title, and how its cells are written."""

    title: str
    csv: str | None = None
    """The CSV header where it differs from the title."""
    digits: int | None = None
    """Significant digits of its numbers, summaries and estimates (default: 4 for a summary, 3 for an estimate)."""
    style: str = ""
    """'percent': fractions as percentages; 'of': counts as 'k of n' (default 'k/n')."""


@dataclass(frozen=True)
class Table:
    """One of the report's tables: ``name`` is its CSV file's stem, each row has a cell per column."""

    name: str
    columns: tuple[Column, ...]
    rows: list[tuple]

    @property
    def titles(self) -> tuple[str, ...]:
        return tuple(c.title for c in self.columns)


def columns(*titles, **digits) -> tuple[Column, ...]:
    """Columns of these titles; ``digits`` maps a column's position (``c3=2``) to its digits."""
    return tuple(Column(t, digits=digits.get(f"c{i}")) for i, t in enumerate(titles))


class Count(NamedTuple):
    """``k`` of ``n`` (seeds that balanced, seeds lower)."""

    k: int
    n: int


@dataclass(frozen=True)
class Claim:
    """Whether a run of ``better`` beats a run of ``worse`` at ``what`` (a verb phrase: 'needs fewer episodes
    than'): the probability of improvement with its interval, and the difference it supports, claimed only
    where the interval excludes 0.5."""

    p: Estimate
    better: str
    worse: str
    what: str

    @property
    def decision(self) -> str:
        """'unmeasurable' (no values on one side), 'no interval' (too few seeds), 'undecided' (the interval
        includes 0.5) or 'decided'."""
        if not math.isfinite(self.p.value):
            return "unmeasurable"
        if not (math.isfinite(self.p.low) and math.isfinite(self.p.high)):
            return "no interval"
        return "decided" if self.p.excludes(0.5) else "undecided"

    @property
    def winner(self) -> tuple[str, str]:
        """(winner, loser) of a decided claim."""
        return (self.better, self.worse) if self.p.low > 0.5 else (self.worse, self.better)


def claim(a, b, better: str, worse: str, what: str, lower_is_better: bool = True) -> Claim:
    """The :class:`Claim` that values ``a`` (of ``better``) beat values ``b`` (of ``worse``)."""
    return Claim(probability_of_improvement(a, b, lower_is_better=lower_is_better), better, worse, what)


@dataclass(frozen=True)
class Versus:
    """A probability of improvement against a named reference group (table (e)); None for the reference
    itself."""

    reference: str
    p: Estimate | None


# --- training ----------------------------------------------------------------------------------------------


def episodes_stats(results: dict):
    """Episodes to the first success, to the paper's criterion on its cumulative average (None where never)
    and wall s to success."""
    succ = [r.first_success for r in results.values()]
    paper = [r.first_paper_cumulative for r in results.values()]
    walls = [r.rows[r.first_success - 1]["wall_s"] for r in results.values() if r.first_success]
    return succ, paper, walls


def episodes_to_success(results: dict, budget: int) -> list[float]:
    """Each seed's episodes to success, a seed that never solved counted at ``budget``."""
    return censored(episodes_stats(results)[0], budget)


def _solved(results: dict) -> int:
    return sum(r.first_success is not None for r in results.values())


@dataclass(frozen=True)
class LearningVerdict:
    """Which agent needs fewer episodes with one preset: DDPG against improved DDPG over seeds."""

    preset: str
    budget: int
    seeds: tuple[int, int]
    solved: tuple[int, int]
    iqm: tuple[Estimate, Estimate]
    claim: Claim


def verdict(training: dict, plan) -> list[LearningVerdict]:
    """Which agent learns faster with each preset (episodes to success, IQM with 95 % CI)."""
    out = []
    for preset, budget in (("fast", plan.fast_episodes), ("paper", plan.paper_episodes)):
        a, b = training.get(("ddpg", preset)), training.get(("improved-ddpg", preset))
        if not a or not b:
            continue
        ea, eb = episodes_to_success(a, budget), episodes_to_success(b, budget)
        out.append(LearningVerdict(preset, budget, (len(a), len(b)), (_solved(a), _solved(b)),
                                   (interval(ea, "iqm"), interval(eb, "iqm")),
                                   claim(eb, ea, "improved DDPG", "DDPG", "needs fewer episodes than")))
    return out


@dataclass(frozen=True)
class HoldingVerdict:
    """Which agent's policies hold the pole closer to upright in one experiment (settled max |θ|)."""

    experiment: str
    preset: str
    seeds: tuple[int, int]
    iqm: tuple[Estimate, Estimate]
    claim: Claim


def holding_verdict(all_runs: list[ControllerRuns], preset: str = "fast") -> list[HoldingVerdict]:
    """DDPG against improved DDPG on the settled max |θ| of each experiment."""
    by_label = {r.label: r for r in all_runs}
    if "ddpg" not in by_label or "improved-ddpg" not in by_label:
        return []
    out = []
    for exp in EXPERIMENTS:
        a = [m["settled_max_abs_theta"] for m in by_label["ddpg"].metrics[exp]]
        b = [m["settled_max_abs_theta"] for m in by_label["improved-ddpg"].metrics[exp]]
        out.append(HoldingVerdict(exp, preset, (len(a), len(b)), (interval(a, "iqm"), interval(b, "iqm")),
                                  claim(b, a, "improved DDPG", "DDPG", "holds the pole closer than")))
    return out


TABLE_B = columns("agent", "preset", "seeds", "solved", "episodes to success", "reached a controller",
                  "episodes to a controller", "met paper criterion (cumulative)", "episodes to it",
                  f"met windowed criterion (last {TrainConfig().paper_window})", "episodes to it", "wall s to success",
                  c11=3)


def training_table(training: dict) -> Table:
    """Table (b): per agent and preset, seeds solved and episodes to success, to a controller (the validation suite
    held, :mod:`invpend.training.validation`) and to the paper's criterion on either average."""
    rows = []
    for (agent, preset), results in sorted(training.items()):
        succ, paper, walls = episodes_stats(results)
        window = [r.first_paper for r in results.values()]
        controller = [r.first_controller for r in results.values()]
        rows.append((agent, preset, len(results), sum(s is not None for s in succ), summary(succ),
                     sum(c is not None for c in controller), summary(controller), sum(p is not None for p in paper),
                     summary(paper),
                     sum(p is not None for p in window), summary(window), summary(walls)))
    return Table("b_episodes_to_solve", TABLE_B, rows)


TABLE_E = columns("group", "seeds", "solved", "median [95 % CI]", "IQM [95 % CI]",
                  "probability of improvement [95 % CI]", c5=2)


def statistics_table(training: dict, ablation: dict, plan) -> Table:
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
            p = probability_of_improvement(e, episodes_to_success(ref, budget)) if agent != "ddpg" and ref else None
            rows.append((f"{agent}, {preset} preset", len(res), _solved(res), interval(e, "median"),
                         interval(e, "iqm"), Versus("DDPG", p)))
    full = ablation.get("improved (all three)")
    for variant, (results, _) in ablation.items():
        if variant == "improved (all three)" or not full:
            continue
        e = episodes_to_success(results, plan.fast_episodes)
        p = probability_of_improvement(e, episodes_to_success(full[0], plan.fast_episodes))
        rows.append((f"{variant}, fast preset", len(results), _solved(results), interval(e, "median"),
                     interval(e, "iqm"), Versus("all three", p)))
    return Table("e_statistics", TABLE_E, rows)


TABLE_G = columns("agent", "preset", "seeds with checks", "mean Q0 − true return [95 % CI]")


def overestimation_table(training: dict) -> Table:
    """Table (g): the critic's Q0 at hanging minus the true discounted return there, averaged over each
    seed's checks, then its mean over seeds with a 95 % CI (positive: overestimation)."""
    rows = []
    for (agent, preset), results in sorted(training.items()):
        per_seed = [float(np.mean(b)) for b in (_biases(r.rows) for r in results.values()) if b]
        rows.append((agent, preset, len(per_seed), interval(per_seed, "mean")))
    return Table("g_overestimation", TABLE_G, rows)


def _biases(rows) -> list[float]:
    return [r["q0_hanging"] - r["true_q0"] for r in rows if r.get("true_q0") is not None]


# --- the experiments ---------------------------------------------------------------------------------------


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
AGREEMENT = 0.25
"""Ours and the paper's agree when within this fraction of the paper's value."""


class Ours(NamedTuple):
    """Our measurement beside one of the paper's figures, for one agent."""

    value: Summary  # the comparable value: episodes to the paper's criterion, or the settled metric
    strict: Summary | None  # the balance-phase value (None for the training figure)
    balanced: int  # seeds whose policy balanced in the experiment (training figure: seeds that met it)
    seeds: int


def _ours(figure: PaperFigure, agent: str, training: dict, runs_by_label: dict) -> Ours:
    if figure.experiment is None:
        res = training.get((agent, "paper"))
        vals = episodes_stats(res)[1] if res else []
        return Ours(summary(vals), None, sum(v is not None for v in vals), len(vals))
    runs = runs_by_label.get(agent)
    ms = runs.metrics[figure.experiment] if runs else []
    settled, strict = QUANTITIES[figure.quantity or ""]  # a figure of an experiment has its quantity
    return Ours(summary(m[settled] for m in ms), summary(m[strict] for m in ms), sum(m["balanced"] for m in ms),
                len(ms))


TABLE_A = columns("figure", "paper DDPG", "ours DDPG", "paper improved DDPG", "ours improved DDPG")


def table_a_runs(all_runs: list[ControllerRuns], faithful: list[ControllerRuns], quick: bool
                 ) -> tuple[dict, list[str]]:
    """The runs table (a) shows, by agent, and the agents shown by a substitute: the paper preset's policies (the
    faithful reproduction); in a quick run, an agent none of whose paper-preset seeds balanced in either experiment
    shows its fast preset's policies instead, so that a newcomer sees the comparison. The full run stays the
    paper's."""
    runs = {r.label: r for r in (faithful or all_runs)}
    if not (quick and faithful):
        return runs, []
    fast = {r.label: r for r in all_runs}
    substituted = [label for label, r in runs.items() if label in fast and not any(
        m["balanced"] for ms in r.metrics.values() for m in ms)]
    return runs | {label: fast[label] for label in substituted}, substituted


def paper_table(training: dict, runs_by_label: dict) -> Table:
    """Table (a): each of the paper's figures with ours for DDPG and improved DDPG."""
    return Table("a_paper_vs_ours", TABLE_A, [
        (f.label, f.ddpg, _ours(f, "ddpg", training, runs_by_label), f.improved,
         _ours(f, "improved-ddpg", training, runs_by_label)) for f in PAPER])


@dataclass(frozen=True)
class Disagreement:
    """An agent's value beside one of the paper's figures that is missing or more than :data:`AGREEMENT`
    apart from it."""

    agent: str
    figure: str
    paper: float
    ours: Ours

    @property
    def apart(self) -> float:
        """The relative difference (NaN where we have no value)."""
        return abs(self.ours.value.median - self.paper) / abs(self.paper)


def disagreements(table_a: Table) -> list[Disagreement]:
    """Where our median disagrees with the paper's (outside ±25 %, or missing)."""
    out = []
    for label, paper_ddpg, ddpg, paper_improved, improved in table_a.rows:
        for agent, paper_v, mine in (("DDPG", paper_ddpg, ddpg), ("improved DDPG", paper_improved, improved)):
            median = mine.value.median
            if not math.isfinite(median) or abs(median - paper_v) > AGREEMENT * abs(paper_v):
                out.append(Disagreement(agent, label, paper_v, mine))
    return out


CONTROLLER_COLUMNS = ("controller", "experiment", "start", *TABLED)


def controller_table(all_runs: list[ControllerRuns]) -> Table:
    """Table (d): the metrics of the trajectory each controller shows (its first seed's run)."""
    rows = []
    for runs in all_runs:
        for exp in EXPERIMENTS:
            m = runs.metrics[exp][0]  # the metrics of runs.shown[exp], computed when it was simulated
            rows.append((runs.label, exp, runs.initial, *(m[k] for k in TABLED)))
    return Table("d_controllers", columns(*CONTROLLER_COLUMNS), rows)


TABLE_C = (Column("variant", "variant (fast preset)"), Column("seeds"), Column("solved"),
           Column("episodes to success"), Column("wall s", digits=3),
           Column("white noise settled max angle (rad)", "white noise settled max angle rad"),
           Column("pulse recovery s"), Column("balanced in pulse"))


def ablation_table(ablation: dict) -> Table:
    """Table (c): per variant of improved DDPG, training and the policies' key metrics."""
    rows = []
    for variant, (results, runs) in ablation.items():
        succ, _, walls = episodes_stats(results)
        wn = summary(m["settled_max_abs_theta"] for m in runs.metrics["white-noise"])
        pr = summary(m["recovery_time"] for m in runs.metrics["pulse"])
        bal = sum(m["balanced"] for m in runs.metrics["pulse"])
        rows.append((variant, len(results), sum(s is not None for s in succ), summary(succ), summary(walls), wn, pr,
                     Count(bal, len(runs.metrics["pulse"]))))
    return Table("c_ablation", TABLE_C, rows)


SETTLED = ("settled_max_abs_theta", "settled_max_abs_x_dot", "settled_max_abs_theta_dot", "recovery_time")
TABLE_F = columns("agent", "preset", "experiment", "seeds", "settled max θ (rad)", "settled max ẋ (m/s)",
                  "settled max θ̇ (rad/s)", "recovery s (pulses that settled)")


def settled_rows(all_runs: list[ControllerRuns], preset: str) -> list[tuple]:
    """The agents' settled metrics in both experiments, IQM with 95 % CI over seeds."""
    rows = []
    for runs in all_runs:
        if runs.label not in AGENTS:
            continue
        for exp in EXPERIMENTS:
            rows.append((runs.label, preset, exp, len(runs.metrics[exp]),
                         *(interval([m[k] for m in runs.metrics[exp]], "iqm") for k in SETTLED)))
    return rows


def settled_table(all_runs: list[ControllerRuns], faithful: list[ControllerRuns]) -> Table:
    """Table (f): the fast-preset agents' settled metrics, then the paper-preset ones'."""
    return Table("f_settled_intervals", TABLE_F, settled_rows(all_runs, "fast") + settled_rows(faithful, "paper"))


TABLE_I = (*columns("agent", "experiment", "metric", "seeds", "first success: median [95% CI]",
                    "kept: median [95% CI]", "kept − first, per seed: median [95% CI]"),
           Column("seeds lower with the kept policy", style="of"))
KEPT_METRICS = ("settled_max_abs_theta", "settled_max_abs_x_dot", "recovery_time")


def kept_table(kept) -> Table:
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
                rows.append((best.label, exp, key, len(seeds), interval(a, "median"), interval(b, "median"),
                             interval(diff, "median"), Count(sum(d < 0 for d in diff), len(diff))))
    return Table("i_kept_vs_first_success", TABLE_I, rows)


# --- every agent side by side ------------------------------------------------------------------------------

TABLE_J1 = columns("agent", "seeds", "solved", "episodes: median [95% CI]", "episodes: IQM [95% CI]",
                   "steps to success: median [95% CI]", "wall s to success: median [95% CI]")
TABLE_J2 = columns("metric", "A", "B", "P(A better than B) [95% CI]", "verdict", c3=2)
AGENT_METRICS = (("episodes to success", None, True), ("settled max |θ|, white noise", "white-noise", True),
                 ("settled max |θ|, pulse", "pulse", True))
"""The comparisons of section (j): (name, experiment or None for episodes to success, lower is better)."""


def _agent_values(metric, training: dict, by_label: dict, agent: str, budget: int) -> list[float]:
    _, experiment, _ = metric
    if experiment is None:
        return episodes_to_success(training.get((agent, "fast"), {}), budget)
    runs = by_label.get(agent)
    return [m["settled_max_abs_theta"] for m in runs.metrics[experiment]] if runs else []


def agents_tables(training: dict, all_runs: list[ControllerRuns], plan, held_agents=None) -> tuple[Table, Table]:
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
        summary_rows.append((agent, len(res), sum(f is not None for f in first), interval(e, "median"),
                             interval(e, "iqm"), interval(steps, "median"), interval(walls, "median")))
    by_label = {r.label: r for r in all_runs}
    metrics = [(name, lambda a, m=(name, exp, low): _agent_values(m, training, by_label, a, plan.fast_episodes), low)
               for name, exp, low in AGENT_METRICS]
    for grid, groups in (held_agents or {}).items():
        metrics.append((f"held fraction, {grid}", lambda a, g=groups: g.get(a, []), False))
    pairs = []
    for name, values, lower in metrics:
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                c = claim(values(a), values(b), a, b, "is better on this metric than", lower_is_better=lower)
                pairs.append((name, a, b, c.p, c))
    return Table("j_agents", TABLE_J1, summary_rows), Table("j_agents_pairs", TABLE_J2, pairs)


# --- robustness --------------------------------------------------------------------------------------------

TABLE_H = (*columns("grid", "controller", "start", "disturbance", "points"), Column("held", style="percent"))


def robustness_table(maps: dict) -> Table:
    """Table (h): every controller's map on each grid and the fraction of it held."""
    rows = [(grid, label, m.initial, m.scenario, len(m.points), m.held_fraction)
            for grid, entries in maps.items() for label, m in entries]
    return Table("h_robustness", TABLE_H, rows)


HELD = (Column("seeds"), Column("held: median [95% CI]", style="percent"), Column("each seed", style="percent"))
TABLE_H2 = (Column("grid"), Column("improved DDPG"), *HELD)
HELD_GROUPS = ("nominal (first success)", "nominal (kept)", "randomised (kept)")
"""The groups of seeds whose held fractions section (h) compares, in the order of its table."""


def _held_row(grid: str, label: str, fractions: list[float]) -> tuple:
    """One row of a held-fractions table: grid, who, seeds, the median with its interval, each seed's."""
    return grid, label, len(fractions), interval(fractions, "median"), list(fractions)


@dataclass(frozen=True)
class HeldClaim:
    """Whether one group's seeds hold more of a grid than another's."""

    grid: str
    seeds: tuple[int, int]
    claim: Claim


def _holds_more(grid: str, groups: dict, better: str, worse: str) -> HeldClaim:
    return HeldClaim(grid, (len(groups[better]), len(groups[worse])),
                     claim(groups[better], groups[worse], better, worse, "holds more of the grid than",
                           lower_is_better=False))


def randomised_table(held: dict) -> tuple[Table, list[HeldClaim]]:
    """The held fractions of improved DDPG trained with and without domain randomisation, and of the nominal
    runs' first-success policies, over seeds; whether randomisation and keeping the best policy hold more."""
    rows, claims = [], []
    for grid, groups in held.items():
        rows += [_held_row(grid, group, fractions) for group, fractions in groups.items()]
        first_success, kept, randomised = HELD_GROUPS
        claims += [_holds_more(grid, groups, better, worse) for better, worse in ((randomised, kept),
                                                                               (kept, first_success))]
    return Table("h_randomised", TABLE_H2, rows), claims


TABLE_K = (Column("grid"), Column("controller"), *HELD)
RIG_GROUP = "hardware (kept)"
"""The group of section (k) compared with the others: improved DDPG trained with ``--preset hardware``."""


def rig_table(maps: dict, held: dict) -> tuple[Table, list[HeldClaim]]:
    """Table (k): energy-LQR and improved DDPG trained on the nominal plant, with randomisation and with the
    hardware preset, on grids of the effects of real rigs; whether the hardware agent holds more."""
    rows, claims = [], []
    for grid, entries in maps.items():
        rows += [(grid, "energy-LQR", 1, m.held_fraction, m.held_fraction) for label, m in entries
                 if label == "energy-lqr"]
        groups = held.get(grid, {})
        rows += [_held_row(grid, f"improved DDPG, {group}", fractions) for group, fractions in groups.items()]
        claims += [_holds_more(grid, groups, RIG_GROUP, other) for other in groups if other != RIG_GROUP]
    return Table("k_rig", TABLE_K, rows), claims


@dataclass
class Analysis:
    """Every number of the report."""

    tables: dict[str, Any]
    """Section letter -> its :class:`Table` (``"j"``: both of section (j); ``"h2"``: the randomised one)."""
    learning: list[LearningVerdict]
    holding: list[HoldingVerdict]
    disagreements: list[Disagreement]
    claims: dict[str, list[HeldClaim]]
    """``"h"`` and ``"k"``: the held-fraction claims of those sections."""
    substituted: list[str] = field(default_factory=list)
    """The agents whose experiment cells of table (a) show the fast preset's policies (:func:`table_a_runs`)."""


def analyse(training: dict, ablation: dict, all_runs: list[ControllerRuns], plan, faithful=(), robustness=None,
            kept=(), held=None, held_agents=None, rig=None) -> Analysis:
    """Every table and verdict of the report (the arguments as for :func:`invpend.reproduction.report.build`)."""
    shown, substituted = table_a_runs(all_runs, list(faithful), plan.quick)
    table_a = paper_table(training, shown)
    tables: dict[str, Any] = {"a": table_a, "b": training_table(training), "c": ablation_table(ablation),
              "d": controller_table(all_runs), "e": statistics_table(training, ablation, plan),
              "f": settled_table(all_runs, list(faithful)), "g": overestimation_table(training),
              }
    claims = {}
    j = agents_tables(training, all_runs, plan, held_agents)
    if j[0].rows:
        tables["j"] = j
    if robustness:
        tables["h"] = robustness_table(robustness)
        if held:
            tables["h2"], claims["h"] = randomised_table(held)
    if kept:
        tables["i"] = kept_table(kept)
    if rig:
        tables["k"], claims["k"] = rig_table(*rig)
    holding = holding_verdict(all_runs, "fast") + holding_verdict(list(faithful), "paper")
    return Analysis(tables, verdict(training, plan), holding, disagreements(table_a), claims, substituted)
