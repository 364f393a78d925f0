"""The reproduction's report: figures (PNG), tables (CSV), ``report.md`` and ``report.html``.

Table (d) and the response figures come from the saved trajectories (``trajectories/*.csv``), so
every number in them can be recomputed from those files; tables (a) to (c) give medians and ranges
over seeds.
"""

from __future__ import annotations

import csv
import html
import math
from pathlib import Path

import numpy as np

from invpend.experiments import EXPERIMENTS, ControllerRuns, summary

# The paper's figures (spec.md): DDPG, improved DDPG.
PAPER = {
    "training episodes to its criterion": (235, 145),
    "white noise: max speed (m/s)": (0.9027, 0.7092),
    "white noise: max angle (rad)": (0.0892, 0.0759),
    "white noise: max angular velocity (rad/s)": (0.8386, 0.7527),
    "pulse: max speed (m/s)": (0.3821, 0.3595),
    "pulse: max angle (rad)": (0.04243, 0.02551),
    "pulse: max angular velocity (rad/s)": (0.2410, 0.2119),
    "pulse: recovery time (s)": (1.725, 1.388),
}
# "max speed" is the balance phase's largest |x_dot|, and so on (invpend.evaluation); no "|" in labels,
# which would break the Markdown tables.
# Each of ours is given as "spec.md's value / its companion": balance-phase maxima / maxima from 5 s on,
# and recovery in the 2 % band / the 10 % band (invpend.evaluation).
METRIC_KEYS = {
    "max speed (m/s)": ("max_abs_x_dot", "settled_max_abs_x_dot"),
    "max angle (rad)": ("max_abs_theta", "settled_max_abs_theta"),
    "max angular velocity (rad/s)": ("max_abs_theta_dot", "settled_max_abs_theta_dot"),
    "recovery time (s)": ("recovery_time", "recovery_time_10pct"),
}
CONTROLLER_COLUMNS = ("controller", "experiment", "start", "balanced", "swing_up_time", "max_abs_x_dot",
                      "max_abs_theta", "max_abs_theta_dot", "max_abs_x", "recovery_time", "rms_force",
                      "settled_max_abs_x_dot", "settled_max_abs_theta", "settled_max_abs_theta_dot",
                      "recovery_time_10pct")


def fmt(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{value:.{digits}g}"


def fmt_range(med, lo, hi, digits=4) -> str:
    if not math.isfinite(med):
        return "—"
    if lo == hi:
        return fmt(med, digits)
    return f"{fmt(med, digits)} [{fmt(lo, digits)}–{fmt(hi, digits)}]"


def write_csv(path: Path, header, rows) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow(r)


def training_figure(groups: dict, path: Path, title: str) -> None:
    """Episode reward, average reward and Episode Q0 per episode, median and range over seeds (Figs 7-8)."""
    from invpend.plots import _pyplot

    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for (label, results), colour in zip(groups.items(), ["#0072BD", "#D95319", "#77AC30", "#7E2F8E"]):
        runs = [r.rows for r in results.values() if r.rows]
        if not runs:
            continue
        longest = max(len(r) for r in runs)
        for ax, key in zip(axes, ("reward", "avg_reward", "q0")):
            table = np.full((len(runs), longest), np.nan)
            for i, rows in enumerate(runs):
                table[i, : len(rows)] = [row[key] for row in rows]
            episodes = np.arange(1, longest + 1)
            with np.errstate(all="ignore"):
                med = np.nanmedian(table, axis=0)
            ax.plot(episodes, med, color=colour, lw=1.2, label=f"{label} (median of {len(runs)})")
            ax.fill_between(episodes, np.nanmin(table, axis=0), np.nanmax(table, axis=0), color=colour, alpha=0.15)
    for ax, name in zip(axes, ("episode reward", "average reward (last 5)", "Episode Q0")):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[1].axhline(-400, color="k", ls="--", lw=0.8, label="paper's stop value -400")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("episode")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def episodes_stats(results: dict):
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
            ma, mb = float(np.median(sa)), float(np.median(sb))
            faster = "improved DDPG" if mb < ma else "DDPG" if ma < mb else None
            overlap = not (max(sa) < min(sb) or max(sb) < min(sa))
            if faster is None:
                lines.append(f"Both needed a median of {ma:g} episodes to solve.")
            else:
                lines.append(
                    f"{faster} needed fewer episodes to solve (median {min(ma, mb):g} against {max(ma, mb):g}); "
                    + ("the ranges over seeds overlap, so the difference is not larger than the spread over seeds."
                       if overlap else "the ranges over seeds do not overlap: the difference is larger than the spread.")
                    + (f" With {min(len(a), len(b))} seeds this is weak evidence either way." if min(len(a), len(b)) < 5 else "")
                )
    return lines


def paper_comparison(training, runs_by_label):
    """Table (a): the paper's figures with ours beside them (median and range over seeds)."""
    rows = []
    for metric, (p_ddpg, p_imp) in PAPER.items():
        ours = []
        for agent, label in (("ddpg", "ddpg"), ("improved-ddpg", "improved-ddpg")):
            if metric.startswith("training"):
                res = training.get((agent, "paper"))
                vals = episodes_stats(res)[1] if res else []
                med = summary(vals)
                solved = sum(v is not None for v in vals)
                ours.append(f"{fmt_range(*med)} (met on {solved}/{len(vals)} seeds)" if vals else "—")
            else:
                exp, name = metric.split(": ")
                exp = "white-noise" if exp == "white noise" else "pulse"
                runs = runs_by_label.get(label)
                primary, companion = METRIC_KEYS[name]
                ms = runs.metrics[exp] if runs else []
                balanced = sum(m["balanced"] for m in ms)
                settled = [m[companion] for m in ms]
                measured = sum(v is not None and math.isfinite(v) for v in settled)
                text = (f"{fmt_range(*summary(settled))} "
                        f"(spec: {fmt_range(*summary([m[primary] for m in ms]))}; {balanced}/{len(ms)} balanced"
                        + (f", a value on {measured}/{len(ms)}" if measured < len(ms) else "") + ")")
                ours.append(text if ms else "—")
        rows.append((metric, fmt(p_ddpg), ours[0], fmt(p_imp), ours[1]))
    return rows


def disagreements(rows) -> list[str]:
    """Plain sentences where our number disagrees with the paper's (outside ±25 %, or missing)."""
    out = []
    for metric, p_ddpg, o_ddpg, p_imp, o_imp in rows:
        for agent, paper_v, ours in (("DDPG", p_ddpg, o_ddpg), ("improved DDPG", p_imp, o_imp)):
            head = ours.split(" ")[0]
            try:
                mine = float(head)
            except ValueError:
                out.append(f"{agent}, {metric}: the paper reports {paper_v}; we have no value ({ours}).")
                continue
            ref = float(paper_v)
            if abs(mine - ref) > 0.25 * abs(ref):
                word = "higher" if mine > ref else "lower"
                out.append(f"{agent}, {metric}: ours {head} is {word} than the paper's {paper_v} "
                           f"({abs(mine - ref) / abs(ref):.0%} apart).")
    return out


def controller_rows(all_runs: list[ControllerRuns]):
    """Table (d): the metrics of the trajectory each controller shows (its first seed's run)."""
    rows = []
    for runs in all_runs:
        for exp in EXPERIMENTS:
            m = runs.metrics[exp][0]  # the metrics of runs.shown[exp], computed when it was simulated
            rows.append([runs.label, exp, runs.initial] + [m[k] for k in CONTROLLER_COLUMNS[3:]])
    return rows


def build(out: Path, training: dict, ablation: dict, all_runs: list[ControllerRuns], plan, wall_s: float) -> dict:
    """Write every figure, table and both reports into ``out``; returns the paths written."""
    from invpend.plots import plot_overlay, plot_response

    out = Path(out)
    figures, tables = out / "figures", out / "tables"
    traj_dir = out / "trajectories"
    for d in (figures, tables, traj_dir):
        d.mkdir(parents=True, exist_ok=True)
    n_seeds = len(plan.seeds)

    # Figures 7-8: training curves.
    for preset in ("paper", "fast"):
        groups = {agent: training[(agent, preset)] for agent in ("ddpg", "improved-ddpg") if (agent, preset) in training}
        if groups:
            training_figure(groups, figures / f"training-{preset}.png", f"training, {preset} preset")

    # Figures 9-14 and the overlays; the trajectories as CSV.
    for runs in all_runs:
        for exp in EXPERIMENTS:
            traj = runs.shown[exp]
            traj.save_csv(traj_dir / f"{runs.label}-{exp}.csv")
            plot_response(traj, figures / f"response-{runs.label}-{exp}.png", f"{runs.label}, {exp}, from {runs.initial}")
    for exp in EXPERIMENTS:
        plot_overlay({r.label: r.shown[exp] for r in all_runs}, figures / f"overlay-{exp}.png", f"all controllers, {exp}")

    # Tables.
    by_label = {r.label: r for r in all_runs}
    table_a = paper_comparison(training, by_label)
    write_csv(tables / "a_paper_vs_ours.csv", ("figure", "paper DDPG", "ours DDPG", "paper improved DDPG",
                                                "ours improved DDPG"), table_a)
    table_b = []
    for (agent, preset), results in sorted(training.items()):
        succ, paper, walls = episodes_stats(results)
        table_b.append((agent, preset, len(results), sum(s is not None for s in succ),
                        fmt_range(*summary(succ)), sum(p is not None for p in paper), fmt_range(*summary(paper)),
                        fmt_range(*summary(walls), digits=3)))
    write_csv(tables / "b_episodes_to_solve.csv", ("agent", "preset", "seeds", "solved", "episodes to success",
                                                   "met paper criterion", "episodes to paper criterion",
                                                   "wall s to success"), table_b)
    table_c = []
    for variant, (results, runs) in ablation.items():
        succ, _, walls = episodes_stats(results)
        wn = [m["settled_max_abs_theta"] for m in runs.metrics["white-noise"]]
        pr = [m["recovery_time_10pct"] for m in runs.metrics["pulse"]]
        bal = sum(m["balanced"] for m in runs.metrics["pulse"])
        table_c.append((variant, len(results), sum(s is not None for s in succ), fmt_range(*summary(succ)),
                        fmt_range(*summary(walls), digits=3), fmt_range(*summary(wn)), fmt_range(*summary(pr)),
                        f"{bal}/{len(runs.metrics['pulse'])}"))
    write_csv(tables / "c_ablation.csv", ("variant (fast preset)", "seeds", "solved", "episodes to success",
                                          "wall s", "white noise settled max angle rad", "pulse recovery s (10 % band)",
                                          "balanced in pulse"), table_c)
    table_d = controller_rows(all_runs)
    write_csv(tables / "d_controllers.csv", CONTROLLER_COLUMNS, table_d)

    lines = verdict(training, n_seeds)
    differ = disagreements(table_a)
    md = markdown(plan, wall_s, table_a, table_b, table_c, table_d, lines, differ, all_runs)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(to_html(md))
    return {"figures": sorted(figures.iterdir()), "tables": sorted(tables.iterdir())}


def _md_table(header, rows) -> str:
    text = "| " + " | ".join(header) + " |\n| " + " | ".join("---" for _ in header) + " |\n"
    for r in rows:
        text += "| " + " | ".join(fmt(v) if not isinstance(v, str) else v for v in r) + " |\n"
    return text


def markdown(plan, wall_s, table_a, table_b, table_c, table_d, verdict_lines, differ, all_runs) -> str:
    quick = " (QUICK RUN: fewer seeds and episodes; not the full reproduction)" if plan.quick else ""
    seeds = ", ".join(map(str, plan.seeds))
    parts = [
        f"# invpend: reproduction of Hu et al. (2023){quick}\n",
        f"Seeds {seeds}; episode budgets: paper preset {plan.paper_episodes}, fast preset {plan.fast_episodes}; "
        f"this invocation took {wall_s / 60:.1f} min (finished training runs in `runs/` are reused, so a re-run is "
        f"faster than the first).\n",
        "\"Episodes to success\" counts training episodes until the first behavioural success of spec.md (a "
        "deterministic 25 s episode from hanging that stays on the track and holds |θ| < 0.2 rad from 5 s on). "
        "The paper's own criterion (average reward of the last 5 episodes ≥ −400) also fires on episodes that "
        "drive the cart off the track within half a second, so it is reported beside it, not instead of it.\n",
        "Values are the median over seeds with the range in brackets.\n",
        "## Verdict\n",
        "\n".join(f"- {line}" for line in verdict_lines) + "\n",
        "## (a) The paper's figures and ours\n",
        "Experiment metrics for the agents use the fast preset's policies (the paper's preset never swung up here). "
        "Each of ours is first the settled value comparable with the paper's (maxima over t ≥ 5 s; recovery in a "
        "10 % band), then spec.md's definition (maxima over the whole balance phase, which for a swing-up starts "
        "at the catch, |θ| < 0.2 rad; recovery in a 2 % band).\n",
        _md_table(("figure", "paper DDPG", "ours DDPG", "paper improved DDPG", "ours improved DDPG"), table_a),
        "Where we disagree with the paper (more than 25 % apart, or no value):\n",
        ("\n".join(f"- {d}" for d in differ) if differ else "- nowhere") + "\n",
        "## (b) Episodes to the paper's criterion and to behavioural success\n",
        _md_table(("agent", "preset", "seeds", "solved", "episodes to success", "met paper criterion",
                   "episodes to paper criterion", "wall s to success"), table_b),
        "With the fast preset, training episodes start at rest at a random angle, so their rewards are not those "
        "of episodes from hanging; the success check always starts hanging. Shaded: the range over seeds (a seed "
        "stops at its first success, so later episodes show fewer seeds).\n",
        "![training, paper preset](figures/training-paper.png)\n\n![training, fast preset](figures/training-fast.png)\n",
        "## (c) Ablation of the improved agent's changes (fast preset)\n",
        _md_table(("variant", "seeds", "solved", "episodes to success", "wall s", "white noise settled max angle (rad)",
                   "pulse recovery s (10 % band)", "balanced in pulse"), table_c),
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


def to_html(md: str) -> str:
    """A small Markdown-to-HTML rendering of the report (headings, lists, tables, images, paragraphs)."""
    out = ["<!doctype html><html><head><meta charset='utf-8'><title>invpend report</title>",
           "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px}"
           "img{max-width:100%}</style></head><body>"]
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            out.append("<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in rows[0]) + "</tr>")
            for r in rows[2:]:
                out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>")
            out.append("</table>")
            continue
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
        elif line.startswith("!["):
            for img in line.split("\n"):
                alt, src = img[2:].split("](", 1)
                out.append(f"<p><img alt='{html.escape(alt)}' src='{html.escape(src.rstrip(')'))}'></p>")
        elif line.startswith("- "):
            out.append(f"<li>{html.escape(line[2:])}</li>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
        i += 1
    out.append("</body></html>")
    return "\n".join(out)
