"""The paper's four kinds of figure (Figs. 7-18) for a simulated run, as PNG files."""

import os

import numpy as np
from matplotlib.figure import Figure

from .atomic import atomic_path

__all__ = ["plot_run", "FIGURES", "inequality_figure"]

FIGURES = ("feature_errors", "commands", "trajectories", "relative_posture")


def _figure(rows, figsize):
    """A figure outside pyplot (no global backend, no window), with ``rows`` stacked axes."""
    fig = Figure(figsize=figsize)
    axes = fig.subplots(rows, 1, sharex=True) if rows > 1 else fig.subplots()
    return fig, axes


def _save(fig, path):
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def plot_run(result, out_dir, prefix=None):
    """Write the four figures of a run (features, posture, velocities, path) as PNG.

    Parameters
    ----------
    result : Result
    out_dir : str
    prefix : str, optional
        File name prefix (default ``<scenario>_<variant>``).

    Returns
    -------
    dict
        Paths by figure name.
    """
    os.makedirs(out_dir, exist_ok=True)
    s = result.scenario
    prefix = prefix or f"{s.name}_{s.controller.variant}"
    title = (f"{s.name}, variant {s.controller.variant}, {s.simulation.mode}, "
             f"estimator {s.estimator.kind}: {result.message}")
    t = result.t
    paths = {}

    fig, ax = _figure(2, (7, 5))
    ax[0].plot(t, result.xi_tilde[:, 0])
    ax[0].set_ylabel(r"$\tilde\xi_1 = x_m - \xi_{d1}$ [px]")
    ax[1].plot(t, result.xi_tilde[:, 1], color="C1")
    ax[1].set_ylabel(r"$\tilde\xi_2 = d_m - \xi_{d2}$ [px]")
    ax[1].set_xlabel("t [s]")
    fig.suptitle("Image feature errors\n" + title, fontsize=9)
    paths["feature_errors"] = os.path.join(out_dir, f"{prefix}_feature_errors.png")
    _save(fig, paths["feature_errors"])

    fig, ax = _figure(2, (7, 5))
    for i, (label, unit) in enumerate((("v", "m/s"), (r"\omega", "rad/s"))):
        ax[i].plot(t, result.mu_ref[:, i], label=rf"${label}_{{ref}}$ (23)")
        ax[i].plot(t, result.mu_r[:, i], "--", label=rf"${label}_r$ (30)")
        ax[i].plot(t, result.mu[:, i], ":", label=rf"${label}$ (robot)")
        ax[i].set_ylabel(f"[{unit}]")
        ax[i].legend(fontsize=8)
    ax[1].set_xlabel("t [s]")
    fig.suptitle("Control commands\n" + title, fontsize=9)
    paths["commands"] = os.path.join(out_dir, f"{prefix}_commands.png")
    _save(fig, paths["commands"])

    fig, ax = _figure(1, (6, 5))
    pose, tgt = result.pose, result.target
    ax.plot(pose[:, 0], pose[:, 1], label="robot")
    ax.plot(tgt[:, 0], tgt[:, 1], "--", label="target")
    step = max(1, len(t) // 12)
    ax.quiver(pose[::step, 0], pose[::step, 1], np.cos(pose[::step, 2]),
              np.sin(pose[::step, 2]), scale=25, width=0.004, color="C0")
    ax.plot(*pose[0, :2], "o", color="C0")
    ax.plot(*tgt[0], "o", color="C1")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    fig.suptitle("Trajectories\n" + title, fontsize=9)
    paths["trajectories"] = os.path.join(out_dir, f"{prefix}_trajectories.png")
    _save(fig, paths["trajectories"])

    d, phi = result.relative
    fig, ax = _figure(2, (7, 5))
    ax[0].plot(t, d)
    ax[0].set_ylabel("d [m]")
    ax[1].plot(t, np.degrees(phi), color="C1")
    ax[1].set_ylabel(r"$\varphi$ [deg]")
    ax[1].set_xlabel("t [s]")
    fig.suptitle("Relative posture\n" + title, fontsize=9)
    paths["relative_posture"] = os.path.join(out_dir, f"{prefix}_relative_posture.png")
    _save(fig, paths["relative_posture"])
    return paths


def inequality_figure(t, lhs, rhs, title, labels=("left side", "right side")):
    """Both sides of an inequality lhs <= rhs over T, as a pyplot figure (shown inline in a
    notebook).

    Parameters
    ----------
    t : array
        The times T [s] of the grid.
    lhs, rhs : array
        The two sides at every T (``trajectory_sides``).
    title : str
    labels : (str, str)
        Legend entries of the two sides.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, lhs, label=labels[0])
    ax.plot(t, rhs, "--", label=labels[1])
    ax.set_xlabel("T [s]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
