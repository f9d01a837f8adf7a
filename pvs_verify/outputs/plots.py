"""The paper's four kinds of figure (Figs. 7-18) for a simulated run, as PNG files."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from ..runtime.atomic import atomic_path
from ..model.numeric_claims import CONVERGENCE_TOLERANCE

if TYPE_CHECKING:
    from ..model.repair_spec import PerformanceSpec
    from ..model.scenario import Scenario
    from ..numeric.simulation import Result

_Path = TypeVar("_Path", str, os.PathLike[str])

__all__ = ["plot_run", "run_figures", "FIGURES", "caption", "command_peaks", "desired_posture",
           "save_png", "inequality_figure", "sides_figure", "comparison_figure"]

FIGURES = ("feature_errors", "commands", "trajectories", "relative_posture")


def _figure(rows, figsize):
    """A figure outside pyplot (no global backend, no window), with ``rows`` stacked axes."""
    fig = Figure(figsize=figsize, layout="constrained")     # no label cut at an edge
    axes = fig.subplots(rows, 1, sharex=True) if rows > 1 else fig.subplots()
    return fig, axes


def save_png(fig: Figure, path: str | os.PathLike[str]) -> None:
    """Write a Figure as PNG to ``path`` (atomically: a reader never sees half a file)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def plot_run(result: Result, out_dir: str | os.PathLike[str],
             prefix: str | None = None) -> dict[str, str]:
    """Write the four figures of a run (:func:`run_figures`) as PNG.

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
    prefix = prefix or f"{s.name}_{s.controller.label}"
    paths = {}
    for name, fig in run_figures(result).items():
        paths[name] = os.path.join(out_dir, f"{prefix}_{name}.png")
        save_png(fig, paths[name])
    return paths


def run_figures(result: Result) -> dict[str, Figure]:
    """The paper's four kinds of figure of a run, as matplotlib Figures (no pyplot): feature
    errors with the field of view and the convergence tolerance, commands, trajectories and
    relative posture; every axis labelled with its quantity and unit.

    Parameters
    ----------
    result : Result

    Returns
    -------
    dict
        Figure by name (:data:`FIGURES`).
    """
    s = result.scenario
    title = (f"{s.name}, variant {s.controller.label}, {s.simulation.mode}, "
             f"estimator {s.estimator.kind}: {result.message}")
    t = result.t
    figures = {}

    fig, ax = _figure(2, (7, 5))
    ax[0].plot(t, result.xi_tilde[:, 0])
    ax[0].set_ylabel("bearing error\n" + r"$\tilde\xi_1 = x_m - \xi_{d1}$ [px]")
    half = s.camera.image_width / 2
    xd1 = s.controller.xi_d[0]
    for edge in (-half - xd1, half - xd1):          # x_m = +-half: the target leaves the view
        ax[0].axhline(edge, color="0.5", ls="-.", lw=0.8)
    ax[0].text(0.01, 0.02, f"dash-dot: edges of the field of view (x_m = \u00b1{half:g} px)",
               transform=ax[0].transAxes, fontsize=7, color="0.35")
    ax[1].plot(t, result.xi_tilde[:, 1], color="C1")
    ax[1].set_ylabel("width error\n" + r"$\tilde\xi_2 = d_m - \xi_{d2}$ [px]")
    ax[1].set_xlabel("t [s]")
    for a in ax:                                    # the convergence tolerance of conv.error
        for level in (-CONVERGENCE_TOLERANCE, CONVERGENCE_TOLERANCE):
            a.axhline(level, color="C2", ls=":", lw=0.8)
    ax[1].text(0.01, 0.02, f"dotted: convergence tolerance \u00b1{CONVERGENCE_TOLERANCE:g} px",
               transform=ax[1].transAxes, fontsize=7, color="C2")
    fig.suptitle("Image feature errors\n" + title, fontsize=9)
    figures["feature_errors"] = fig

    limits = (s.robot.max_v, s.robot.max_omega)
    fig, ax = _figure(2, (7, 5))
    for i, (label, name, unit) in enumerate((("v", "linear velocity", "m/s"),
                                             (r"\omega", "angular velocity", "rad/s"))):
        ax[i].plot(t, result.mu_ref[:, i], label=rf"${label}_{{ref}}$ (23)")
        ax[i].plot(t, result.mu_r[:, i], "--", label=rf"${label}_r$ (30)")
        ax[i].plot(t, result.mu[:, i], ":", label=rf"${label}$ (robot)")
        ax[i].set_ylabel(f"{name} ${label}$ [{unit}]")
        for sign in (-1, 1):
            ax[i].axhline(sign * limits[i], color="0.4", ls="-.", lw=0.8,
                          label=f"robot's limit \u00b1{limits[i]:g} {unit}" if sign > 0 else None)
        command = np.abs(result.mu_r[:, i])
        if np.isfinite(command).any() and np.nanmax(command) > limits[i]:
            k = int(np.nanargmax(command))             # flagged: a peak above the limit
            ax[i].plot(t[k], result.mu_r[k, i], "v", color="C3", ms=6,
                       label=f"peak {command[k]:.3g} {unit} > limit")
        ax[i].legend(fontsize=7, loc="upper right")
    ax[1].set_xlabel("t [s]")
    fig.suptitle("Control commands\n" + title, fontsize=9)
    figures["commands"] = fig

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
    figures["trajectories"] = fig

    d, phi = result.relative
    d_d, phi_d = desired_posture(s)
    fig, ax = _figure(2, (7, 5))
    ax[0].plot(t, d)
    ax[0].axhline(d_d, color="C2", ls="--", lw=0.8,
                  label=f"desired distance $d_d$ = {d_d:.3g} m (the goal $\\xi_d$)")
    ax[0].legend(fontsize=7, loc="upper right")
    ax[0].set_ylabel("distance d [m]")
    ax[1].plot(t, np.degrees(phi), color="C1")
    ax[1].axhline(np.degrees(phi_d), color="C2", ls="--", lw=0.8,
                  label=rf"desired bearing $\varphi_d$ = {np.degrees(phi_d):.3g} deg")
    ax[1].legend(fontsize=7, loc="lower right")
    ax[1].set_ylabel(r"bearing $\varphi$ [deg]")
    ax[1].set_xlabel("t [s]")
    fig.suptitle("Relative posture\n" + title, fontsize=9)
    figures["relative_posture"] = fig
    return figures


def desired_posture(s: Scenario) -> tuple[float, float]:
    """The relative posture (d_d [m], phi_d [rad]) at which the features equal the goal xi_d:
    (6) inverted, tan(phi) = x_m / f and d = D sqrt(f^2 + x_m^2) / d_m."""
    f, D = s.camera.f, s.camera.D
    x_d, w_d = s.controller.xi_d
    return D * np.hypot(f, x_d) / w_d, float(np.arctan2(x_d, f))


def command_peaks(result: Result) -> list[str]:
    """The commands of a run that exceed the robot's limits, one sentence each (empty when
    every command stays within them): the peak of |v_ref|, |omega_ref| (23) and |v_r|,
    |omega_r| (30), when and by how much, and whether the run saturates its commands."""
    s = result.scenario
    limits = ((s.robot.max_v, "m/s"), (s.robot.max_omega, "rad/s"))
    saturated = s.robot.limits and s.simulation.mode == "sampled"
    out = []
    for signal, names in (("mu_ref", ("v_ref (23)", "\u03c9_ref (23)")),
                          ("mu_r", ("v_r (30)", "\u03c9_r (30)"))):
        values = np.abs(np.asarray(result.signals[signal], dtype=float))
        for i, ((limit, unit), name) in enumerate(zip(limits, names)):
            column = values[:, i]
            if not np.isfinite(column).any() or np.nanmax(column) <= limit:
                continue
            k = int(np.nanargmax(column))
            out.append(f"|{name}| peaks at {column[k]:.3g} {unit} at t = {result.t[k]:.2f} s, "
                       f"{column[k] / limit:.3g} times the robot's limit {limit:g} {unit}"
                       + ("" if saturated else " (this run does not saturate its commands)"))
    return out


def caption(kind: str, result: Result) -> str:
    """What a figure of :func:`run_figures` shows and what to look at in it, in a few
    sentences (with the command peaks above the robot's limits, for ``commands``)."""
    s = result.scenario
    end = f"The run ends at t = {result.t[-1]:.2f} s: {result.message}."
    if kind == "feature_errors":
        final = np.abs(result.xi_tilde[-1])
        return (f"Image feature errors \u03be\u0303\u2081 = x_m \u2212 \u03be_d1 and "
                f"\u03be\u0303\u2082 = d_m \u2212 \u03be_d2 [px]. Look at whether both enter "
                f"the dotted \u00b1{CONVERGENCE_TOLERANCE:g} px band of conv.error and stay "
                f"there, and whether \u03be\u0303\u2081 stays between the dash-dot edges of "
                f"the field of view. {end} Final |\u03be\u0303| = ({final[0]:.3g}, "
                f"{final[1]:.3g}) px.")
    if kind == "commands":
        peaks = command_peaks(result)
        return ("Linear and angular velocity: the kinematic controller's reference \u03bc_ref "
                "(23), the dynamic compensation's command \u03bc_r (30) and the robot's "
                f"velocity \u03bc. Look at the peaks against the dash-dot limits "
                f"(|v| \u2264 {s.robot.max_v:g} m/s, |\u03c9| \u2264 {s.robot.max_omega:g} "
                "rad/s). " + (" ".join(p + "." for p in peaks) if peaks else
                              "Every command stays within the limits.") + f" {end}")
    if kind == "trajectories":
        d_d, _ = desired_posture(s)
        return ("Paths of the robot (solid, arrows along its heading) and of the target "
                "(dashed) in the world frame [m], starting at the dots. Look at whether the "
                f"robot closes in and then follows the target at the desired distance "
                f"d_d = {d_d:.3g} m. {end}")
    if kind == "relative_posture":
        d_d, phi_d = desired_posture(s)
        return ("Distance d [m] and bearing \u03c6 [deg] of the target seen from the camera. "
                f"The dashed lines are the posture the goal \u03be_d stands for (6): "
                f"d_d = {d_d:.3g} m, \u03c6_d = {np.degrees(phi_d):.3g} deg; look at whether "
                f"d and \u03c6 settle on them. {end}")
    raise ValueError(f"unknown figure {kind!r}; one of {FIGURES}")


def _draw_sides(ax, t, lhs, rhs, labels, ylabel):
    """Both sides of lhs <= rhs on ``ax``, the times where lhs > rhs shaded; a log scale where
    both are positive and span more than three decades, a spike near T = 0 clipped (the axis
    label says which). Returns the y label."""
    ax.plot(t, lhs, label=labels[0])
    ax.plot(t, rhs, "--", label=labels[1])
    violated = lhs > rhs
    if violated.any():
        ax.fill_between(t, 0, 1, where=violated, color="C3", alpha=0.15, lw=0,
                        transform=ax.get_xaxis_transform(), label="violated (left > right)")
    ax.set_xlabel("T [s]")
    both = np.concatenate([lhs, rhs])
    positive = both[both > 0]
    if positive.size == both.size and positive.max() > 1e3 * positive.min():
        ax.set_yscale("log")
        ylabel += " (log scale)"
    elif len(t) > 20:
        rest = np.concatenate([lhs[len(t) // 20:], rhs[len(t) // 20:]])
        span = rest.max() - rest.min()
        if span > 0 and (both.max() > rest.max() + 10 * span or both.min() < rest.min() - 10 * span):
            ax.set_ylim(rest.min() - 0.1 * span, rest.max() + 0.1 * span)
            ylabel += " (clipped: a spike near T = 0 is off the axis)"
    return ylabel


def inequality_figure(t: ArrayLike, lhs: ArrayLike, rhs: ArrayLike, title: str,
                      labels: tuple[str, str] = ("left side", "right side"),
                      ylabel: str = "value of each side") -> Figure:
    """Both sides of an inequality lhs <= rhs over T, as a pyplot figure (shown inline in a
    notebook). Sides that span more than three decades are drawn on a log scale (when both are
    positive) and a spike at T = 0 that would flatten the rest is clipped, which the axis says.

    Parameters
    ----------
    t : array
        The times T [s] of the grid.
    lhs, rhs : array
        The two sides at every T (``trajectory_sides``).
    title : str
    labels : (str, str)
        Legend entries of the two sides.
    ylabel : str
        The quantity the sides are, with its unit.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    lhs, rhs = np.asarray(lhs, dtype=float), np.asarray(rhs, dtype=float)
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    ax.set_ylabel(_draw_sides(ax, t, lhs, rhs, labels, ylabel))
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    return fig


def sides_figure(t: ArrayLike, lhs: ArrayLike, rhs: ArrayLike, title: str, V0: float,
                 labels: tuple[str, str] = ("left side", "right side"),
                 ylabel: str = "value of each side") -> Figure:
    """Both sides of a failing inequality lhs <= rhs over T for a report (a Figure outside
    pyplot): the times where it is violated shaded, the worst point marked with the margin
    rhs - lhs there, raw and in units of V(0).

    Parameters
    ----------
    t, lhs, rhs : array
        The grid [s] and the two sides (``checker.trajectory_sides``).
    title : str
    V0 : float
        V(0) of the run (19), the scale of the margin.
    labels, ylabel : as :func:`inequality_figure`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(t, dtype=float)
    lhs, rhs = np.asarray(lhs, dtype=float), np.asarray(rhs, dtype=float)
    fig, ax = _figure(1, (7, 3.5))
    ax.set_ylabel(_draw_sides(ax, t, lhs, rhs, labels, ylabel))
    margin = rhs - lhs
    k = int(np.nanargmin(margin))
    ax.axvline(t[k], color="C3", lw=0.8)
    scaled = f" = {margin[k] / V0:.3g} V(0)" if V0 > 0 else ""
    ax.annotate(f"worst: right \u2212 left = {margin[k]:.3g}{scaled}\nat T = {t[k]:.2f} s",
                (t[k], lhs[k]), xytext=(0.55, 0.85), textcoords="axes fraction", fontsize=8,
                color="C3", arrowprops={"arrowstyle": "->", "color": "C3", "lw": 0.8})
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def comparison_figure(runs: Mapping[str, Result], path: _Path, title: str,
                      spec: PerformanceSpec) -> _Path:

    """Feature errors and commands of several runs of one experiment side by side ({label:
    Result}), with the performance spec drawn in (error_px from settle_s on, max_v,
    max_omega); written as PNG to ``path``, which is returned."""
    fig, axes = _figure(4, (8, 8.5))
    rows = ((r"$\tilde\xi_1$ [px]", "xi_tilde", 0, spec.error_px),
            (r"$\tilde\xi_2$ [px]", "xi_tilde", 1, spec.error_px),
            ("v command [m/s]", "mu_r", 0, spec.max_v),
            (r"$\omega$ command [rad/s]", "mu_r", 1, spec.max_omega))
    for ax, (label, name, i, limit) in zip(axes, rows):
        for k, (who, run) in enumerate(runs.items()):
            ax.plot(run.t, run.signals[name][:, i], color=f"C{k}", lw=1.0,
                    label=f"{who}: {run.message}")
        if name == "xi_tilde":
            ax.hlines([-limit, limit], spec.settle_s, max(r.t[-1] for r in runs.values()),
                      colors="0.4", linestyles="--", lw=0.8)
            ax.axvline(spec.settle_s, color="0.6", lw=0.6)
        else:
            ax.axhline(limit, color="0.4", ls="--", lw=0.8)
            ax.axhline(-limit, color="0.4", ls="--", lw=0.8)
        ax.set_ylabel(label)
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    save_png(fig, path)
    return path
