"""Response and training figures in the paper's style (matplotlib, Agg backend)."""

from __future__ import annotations


# MATLAB's default colour order, which the paper's Figs 9-14 use: x blue, theta red, x_dot yellow,
# theta_dot purple.
PAPER_COLOURS = {"x": "#0072BD", "theta": "#D95319", "x_dot": "#EDB120", "theta_dot": "#7E2F8E"}
LABELS = {"x": "x (m)", "theta": "θ (rad)", "x_dot": "ẋ (m/s)", "theta_dot": "θ̇ (rad/s)"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, axes, names, path, title: str) -> None:
    """Label the four state panels, add the title, save and close."""
    for ax, name in zip(axes, names):
        ax.set_ylabel(LABELS[name])
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)


def plot_response(traj, path, title: str = "") -> None:
    """x, theta (wrapped), x_dot and theta_dot against time, one panel each, like the paper's Figs 9-14."""
    from invpend.task import wrap_angle

    plt = _pyplot()
    series = {
        "x": traj.states[:, 0],
        "theta": wrap_angle(traj.states[:, 2]),
        "x_dot": traj.states[:, 1],
        "theta_dot": traj.states[:, 3],
    }
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for ax, (name, values) in zip(axes, series.items()):
        ax.plot(traj.t, values, color=PAPER_COLOURS[name], lw=1.2)
    _finish(fig, axes, series, path, title)


def plot_overlay(trajectories: dict, path, title: str = "") -> None:
    """Several controllers' responses on shared axes: one panel per state variable."""
    from invpend.task import wrap_angle

    plt = _pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for label, traj in trajectories.items():
        values = [traj.states[:, 0], wrap_angle(traj.states[:, 2]), traj.states[:, 1], traj.states[:, 3]]
        for ax, v in zip(axes, values):
            ax.plot(traj.t, v, lw=1.0, label=label)
    axes[0].legend(loc="upper right", fontsize=8)
    _finish(fig, axes, ["x", "theta", "x_dot", "theta_dot"], path, title)
