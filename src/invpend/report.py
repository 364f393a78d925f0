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

from invpend.agents.ddpg import AGENTS
from invpend.plots import plot_overlay, plot_response, plot_training
from invpend.results import EXPERIMENTS, ControllerRuns, Summary, summary
from invpend.task import BALANCE_ANGLE, SUCCESS_WITHIN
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
# the strict one over the whole balance phase). Maxima: over t >= 5 s / from the catch on; recovery: in a
# 10 % band / in a 2 % band.
QUANTITIES = {
    "max speed (m/s)": ("settled_max_abs_x_dot", "max_abs_x_dot"),
    "max angle (rad)": ("settled_max_abs_theta", "max_abs_theta"),
    "max angular velocity (rad/s)": ("settled_max_abs_theta_dot", "max_abs_theta_dot"),
    "recovery time (s)": ("recovery_time_10pct", "recovery_time"),
}
CONTROLLER_COLUMNS = ("controller", "experiment", "start", "balanced", "swing_up_time", "max_abs_x_dot",
                      "max_abs_theta", "max_abs_theta_dot", "max_abs_x", "recovery_time", "rms_force",
                      "settled_max_abs_x_dot", "settled_max_abs_theta", "settled_max_abs_theta_dot",
                      "recovery_time_10pct")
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
    """Episodes to the first success, to the paper's criterion (None where never) and wall s to success."""
    succ = [r.first_success for r in results.values()]
    paper = [r.first_paper for r in results.values()]
    walls = [r.rows[r.first_success - 1]["wall_s"] for r in results.values() if r.first_success]
    return succ, paper, walls


def verdict(training: dict, n_seeds: int) -> list[str]:
    """Sentences computed from the numbers: which agent solved faster, and whether by more than the spread."""
    lines = []
    for preset in ("fast", "paper"):
        a, b = training.get(("ddpg", preset)), training.get(("improved-ddpg", preset))
        if a is None or b is None:
            continue
        sa = [e for e in episodes_stats(a)[0] if e]
        sb = [e for e in episodes_stats(b)[0] if e]
        name = "the paper's preset" if preset == "paper" else "our fast preset"
        if not sa and not sb:
            lines.append(f"With {name}, neither agent reached a behavioural success on any of {n_seeds} seeds "
                         f"within its episode budget.")
            continue
        lines.append(f"With {name}, DDPG solved {len(sa)}/{len(a)} seeds and improved DDPG {len(sb)}/{len(b)}.")
        if sa and sb:
            lines.append(_faster(sa, sb, min(len(a), len(b))))
    return lines


def _faster(sa: list, sb: list, n_seeds: int) -> str:
    ma, mb = float(np.median(sa)), float(np.median(sb))
    if ma == mb:
        return f"Both needed a median of {ma:g} episodes to solve."
    faster = "improved DDPG" if mb < ma else "DDPG"
    overlap = not (max(sa) < min(sb) or max(sb) < min(sa))
    return (f"{faster} needed fewer episodes to solve (median {min(ma, mb):g} against {max(ma, mb):g}); "
            + ("the ranges over seeds overlap, so the difference is not larger than the spread over seeds."
               if overlap else "the ranges over seeds do not overlap: the difference is larger than the spread.")
            + (f" With {n_seeds} seeds this is weak evidence either way." if n_seeds < 5 else ""))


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
    """Table (b): per agent and preset, seeds solved and episodes to success and to the paper's criterion."""
    rows = []
    for (agent, preset), results in sorted(training.items()):
        succ, paper, walls = episodes_stats(results)
        rows.append((agent, preset, len(results), sum(s is not None for s in succ), fmt_range(summary(succ)),
                     sum(p is not None for p in paper), fmt_range(summary(paper)), fmt_range(summary(walls), 3)))
    return rows


def ablation_rows(ablation: dict):
    """Table (c): per variant of improved DDPG, training and the policies' key metrics."""
    rows = []
    for variant, (results, runs) in ablation.items():
        succ, _, walls = episodes_stats(results)
        wn = summary(m["settled_max_abs_theta"] for m in runs.metrics["white-noise"])
        pr = summary(m["recovery_time_10pct"] for m in runs.metrics["pulse"])
        bal = sum(m["balanced"] for m in runs.metrics["pulse"])
        rows.append((variant, len(results), sum(s is not None for s in succ), fmt_range(summary(succ)),
                     fmt_range(summary(walls), 3), fmt_range(wn), fmt_range(pr), f"{bal}/{len(runs.metrics['pulse'])}"))
    return rows


TABLE_A = ("figure", "paper DDPG", "ours DDPG", "paper improved DDPG", "ours improved DDPG")
TABLE_B = ("agent", "preset", "seeds", "solved", "episodes to success", "met paper criterion",
           "episodes to paper criterion", "wall s to success")
TABLE_C = ("variant", "seeds", "solved", "episodes to success", "wall s", "white noise settled max angle (rad)",
           "pulse recovery s (10 % band)", "balanced in pulse")
CSV_C = ("variant (fast preset)", "seeds", "solved", "episodes to success", "wall s",
         "white noise settled max angle rad", "pulse recovery s (10 % band)", "balanced in pulse")


def build(out: Path, training: dict, ablation: dict, all_runs: list[ControllerRuns], plan, wall_s: float) -> dict:
    """Write every figure, table and both reports into ``out``; returns the paths written."""
    out = Path(out)
    figures, tables = out / "figures", out / "tables"
    traj_dir = out / "trajectories"
    for d in (figures, tables, traj_dir):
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

    comparison = paper_comparison(training, {r.label: r for r in all_runs})
    table_a = [(f.label, fmt(f.ddpg), a.text(), fmt(f.improved), b.text()) for f, a, b in comparison]
    table_b, table_c, table_d = training_rows(training), ablation_rows(ablation), controller_rows(all_runs)
    write_csv(tables / "a_paper_vs_ours.csv", TABLE_A, table_a)
    write_csv(tables / "b_episodes_to_solve.csv", TABLE_B, table_b)
    write_csv(tables / "c_ablation.csv", CSV_C, table_c)
    write_csv(tables / "d_controllers.csv", CONTROLLER_COLUMNS, table_d)

    md = markdown(plan, wall_s, table_a, table_b, table_c, table_d, verdict(training, len(plan.seeds)),
                  disagreements(comparison), all_runs, defaults)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(to_html(md))
    return {"figures": sorted(figures.iterdir()), "tables": sorted(tables.iterdir())}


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
        f"after every training episode. The paper's own criterion (average reward of the last "
        f"{defaults.paper_window} episodes ≥ {threshold}) also fires on episodes that drive the cart off the track "
        f"within half a second, a local optimum that scores better than hanging, so it is reported beside it, not "
        f"instead of it.\n"
    )


def markdown(plan, wall_s, table_a, table_b, table_c, table_d, verdict_lines, differ, all_runs,
             defaults: TrainConfig) -> str:
    quick = " (QUICK RUN: fewer seeds and episodes; not the full reproduction)" if plan.quick else ""
    seeds = ", ".join(map(str, plan.seeds))
    parts = [
        f"# invpend: reproduction of Hu et al. (2023){quick}\n",
        f"Seeds {seeds}; episode budgets: paper preset {plan.paper_episodes}, fast preset {plan.fast_episodes}; "
        f"this invocation took {wall_s / 60:.1f} min (finished training runs in `runs/` are reused, so a re-run is "
        f"faster than the first).\n",
        _terms(defaults),
        "Values are the median over seeds with the range in brackets. The *paper preset* uses the paper's "
        "hyperparameters; the *fast preset* is ours (the value of hanging for ever bootstrapped after leaving the "
        "track, training episodes from random angles, a random warm-up, stronger Gaussian exploration).\n",
        "## Verdict\n",
        "\n".join(f"- {line}" for line in verdict_lines) + "\n",
        "## (a) The paper's figures and ours\n",
        "Experiment metrics for the agents use the fast preset's policies (the paper's preset never swung up here). "
        "Each of ours is first the settled value comparable with the paper's (maxima over t ≥ 5 s, when the pulses "
        "start; recovery: from a pulse's onset until |θ| stays within 10 % of that pulse's peak before the next "
        f"pulse), then, after \"balance phase:\", the strict value: maxima over the whole balance phase, which for a "
        f"swing-up starts at the catch (the first moment from which |θ| < {BALANCE_ANGLE:g} rad holds to the end), "
        "and recovery in a 2 % band.\n",
        _md_table(TABLE_A, table_a),
        f"Where we disagree with the paper (more than {AGREEMENT * 100:g} % apart, or no value):\n",
        ("\n".join(f"- {d}" for d in differ) if differ else "- nowhere") + "\n",
        "## (b) Episodes to the paper's criterion and to behavioural success\n",
        _md_table(TABLE_B, table_b),
        "With the fast preset, training episodes start at rest at a random angle, so their rewards are not those "
        "of episodes from hanging; the success check always starts hanging. Shaded: the range over seeds (a seed "
        "stops at its first success, so later episodes show fewer seeds).\n",
        "![training, paper preset](figures/training-paper.png)\n\n"
        "![training, fast preset](figures/training-fast.png)\n",
        "## (c) Ablation of the improved agent's changes (fast preset)\n",
        _md_table(TABLE_C, table_c),
        "## (d) All controllers side by side\n",
        "From the trajectories in `trajectories/` (for an agent: its first seed that solved). Recovery time: "
        "mean over the pulses after balance; — where |θ| does not settle within 2 % of the pulse's peak before "
        "the next pulse.\n",
        _md_table(CONTROLLER_COLUMNS, table_d),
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
