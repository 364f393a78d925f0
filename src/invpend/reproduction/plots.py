"""Response and training figures in the paper's style.

Figures are made with matplotlib's object API (``Figure``), not pyplot, so drawing them chooses no backend
and leaves the user's matplotlib state as it was."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from invpend.envs.task import wrap_angle
from invpend.reproduction.stats import solved_by_episode

# MATLAB's default colour order, which the paper's Figs 9-14 use: x blue, theta red, x_dot yellow,
# theta_dot purple.
PAPER_COLOURS = {"x": "#0072BD", "theta": "#D95319", "x_dot": "#EDB120", "theta_dot": "#7E2F8E"}
COLOURS = ["#0072BD", "#D95319", "#77AC30", "#7E2F8E"]
LABELS = {"x": "x (m)", "theta": "θ (rad)", "x_dot": "ẋ (m/s)", "theta_dot": "θ̇ (rad/s)"}


def _subplots(figsize, *grid, **kwargs):
    """A figure and its axes, as ``pyplot.subplots`` gives them, with no pyplot state."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kwargs)


def _finish(fig, axes, names, path, title: str) -> None:
    """Label the four state panels, add the title and save."""
    for ax, name in zip(axes, names, strict=False):
        ax.set_ylabel(LABELS[name])
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


ZOOM_FROM = 5.0
"""The response figures' second column starts here (s): the disturbance phase, when the pulses start."""


def plot_response(traj, path, title: str = "") -> None:
    """x, theta (wrapped), x_dot and theta_dot against time, one panel each, like the paper's Figs 9-14;
    for a run longer than 5 s, a second column zooms on t >= 5 s, where a swing-up no longer sets the scale."""
    series = {
        "x": traj.states[:, 0],
        "theta": wrap_angle(traj.states[:, 2]),
        "x_dot": traj.states[:, 1],
        "theta_dot": traj.states[:, 3],
    }
    zoom = traj.t[-1] > ZOOM_FROM + 1.0
    fig, grid = _subplots((13 if zoom else 8, 8), 4, 2 if zoom else 1, sharex="col", squeeze=False)
    late = traj.t >= ZOOM_FROM - 1e-9
    for row, (name, values) in enumerate(series.items()):
        grid[row, 0].plot(traj.t, values, color=PAPER_COLOURS[name], lw=1.2)
        if zoom:
            grid[row, 1].plot(traj.t[late], values[late], color=PAPER_COLOURS[name], lw=1.2)
            grid[row, 1].grid(alpha=0.3)
            _mark_pulses(grid[row, 1], traj)
    if zoom:
        grid[0, 1].set_title(f"t ≥ {ZOOM_FROM:g} s: the disturbance phase")
        grid[-1, 1].set_xlabel("t (s)")
    _finish(fig, list(grid[:, 0]), series, path, title)


def _mark_pulses(ax, traj) -> None:
    for onset in getattr(traj, "pulse_onsets", ()):
        ax.axvline(onset, color="k", lw=0.6, ls=":")


def plot_overlay(trajectories: dict, path, title: str = "") -> None:
    """Several controllers' responses on shared axes: one panel per state variable."""
    fig, axes = _subplots((8, 8), 4, 1, sharex=True)
    for label, traj in trajectories.items():
        values = [traj.states[:, 0], wrap_angle(traj.states[:, 2]), traj.states[:, 1], traj.states[:, 3]]
        for ax, v in zip(axes, values, strict=False):
            ax.plot(traj.t, v, lw=1.0, label=label)
    axes[0].legend(loc="upper right", fontsize=8)
    _finish(fig, axes, ["x", "theta", "x_dot", "theta_dot"], path, title)


def plot_training(groups: dict, path, title: str, paper_threshold: float, paper_window: int) -> None:
    """Episode reward, average reward and Episode Q0 per episode, median and range over seeds (Figs 7-8).

    :param groups: label -> {seed: :class:`~invpend.runs.runner.RunResult`}
    """
    fig, axes = _subplots((8, 8), 3, 1, sharex=True)
    for (label, results), colour in zip(groups.items(), COLOURS, strict=False):
        runs = [r.rows for r in results.values() if r.rows]
        if not runs:
            continue
        longest = max(len(r) for r in runs)
        for ax, key in zip(axes, ("reward", "avg_reward", "q0"), strict=False):
            table = np.full((len(runs), longest), np.nan)
            for i, rows in enumerate(runs):
                table[i, : len(rows)] = [row[key] for row in rows]
            episodes = np.arange(1, longest + 1)
            with np.errstate(all="ignore"):
                med = np.nanmedian(table, axis=0)
            ax.plot(episodes, med, color=colour, lw=1.2, label=f"{label} (median of {len(runs)})")
            ax.fill_between(episodes, np.nanmin(table, axis=0), np.nanmax(table, axis=0), color=colour, alpha=0.15)
    for ax, name in zip(axes, ("episode reward", f"average reward (last {paper_window})", "Episode Q0"), strict=False):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[1].axhline(paper_threshold, color="k", ls="--", lw=0.8, label=f"paper's stop value {paper_threshold:g}")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("episode")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_solved(episodes: dict, budget: int, path, title: str) -> None:
    """The fraction of seeds solved by each episode, with exact 95 % binomial bands, one curve per agent.

    :param episodes: label -> each seed's first successful episode (None: never)
    """
    fig, ax = _subplots((8, 4))
    for (label, eps), colour in zip(episodes.items(), COLOURS, strict=False):
        k, frac, low, high = solved_by_episode(eps, budget)
        ax.step(k, frac, where="post", color=colour, label=f"{label} ({len(eps)} seeds)")
        ax.fill_between(k, low, high, step="post", color=colour, alpha=0.15)
    ax.set_xlabel("training episode")
    ax.set_ylabel("fraction of seeds solved")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_overestimation(groups: dict, path, title: str) -> None:
    """The critic's Q0 at hanging (solid) and the true discounted return there (dashed) against the
    episode, median over the seeds checked at that episode.

    :param groups: label -> {seed: :class:`~invpend.runs.runner.RunResult`}
    """
    fig, ax = _subplots((8, 4))
    for (label, results), colour in zip(groups.items(), COLOURS, strict=False):
        by_episode: dict[int, list] = {}
        for r in results.values():
            for row in r.rows:
                if row.get("true_q0") is not None:
                    by_episode.setdefault(row["episode"], []).append((row["q0_hanging"], row["true_q0"]))
        if not by_episode:
            continue
        ep = np.array(sorted(by_episode))
        q0 = np.array([np.median([v[0] for v in by_episode[e]]) for e in ep])
        true = np.array([np.median([v[1] for v in by_episode[e]]) for e in ep])
        ax.plot(ep, q0, color=colour, lw=1.2, label=f"{label}: critic's Q0")
        ax.plot(ep, true, color=colour, lw=1.2, ls="--", label=f"{label}: true return")
    ax.set_xlabel("training episode")
    ax.set_ylabel("discounted value at hanging")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8, loc="lower right")
    else:
        ax.text(0.5, 0.5, "no checks yet (runs shorter than the check interval)", ha="center", transform=ax.transAxes)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def plot_robustness(m, path) -> None:
    """A robustness map: for two axes, a heatmap of the settled max |θ| where the pole is held (grey where
    it is not); for one axis, held and settled max |θ| against it."""
    held, late = m.results["held"], m.results["settled_max_abs_theta"]
    seen = ", velocities estimated" if m.velocities == "estimated" else ""
    title = f"{m.controller} (from {m.initial}{seen}): held on {np.mean(held):.0%} of the grid"
    if len(m.axes) == 1:
        fig, ax = _subplots((7, 3.5))
        x = np.asarray(m.axes[0].values)
        ax.plot(x, np.where(held, late, np.nan), "o-", color=COLOURS[0], label="settled max |θ| (rad), where held")
        ax.scatter(x[~held], np.zeros((~held).sum()), marker="x", color="k", label="not held")
        ax.set_xlabel(m.axes[0].label)
        ax.legend(fontsize=8)
    else:
        a, b = m.axes[0], m.axes[1]
        grid = np.where(held, late, np.nan).reshape(len(a.values), len(b.values), -1)[..., 0]
        fig, ax = _subplots((6.5, 5))
        ax.set_facecolor("#bbbbbb")
        image = ax.pcolormesh(np.asarray(b.values), np.asarray(a.values), grid, shading="nearest", cmap="viridis")
        fig.colorbar(image, ax=ax, label="settled max |θ| (rad); grey: not held")
        ax.set_xlabel(b.label)
        ax.set_ylabel(a.label)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
