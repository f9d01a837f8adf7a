# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 5. Experiments 1-3 (Section 5), both controller variants
#
# The paper's control objective (Section 4) is
#
# $$\lim_{t\to\infty}\tilde\xi(t) = 0,\qquad \tilde\xi = \xi - \xi_d,$$
#
# and Section 5 reports three experiments with a real Pioneer 3-DX: a static target with
# $\xi_d = (0, 270)$ px (experiment 1), and a target moving along a straight line (2) and along
# a curve (3) with $\xi_d = (0, 170)$ px, all with the gains
# $k_1 = 0.25, k_2 = 15, a_1 = 70, a_2 = 100, b_1 = 20, c_1 = 30, b_2 = 30, c_2 = 20$,
# $K_c = \mathrm{diag}(70, 4)$. It states that in all three the robot reaches and keeps the
# desired posture relative to the target. Its figures are missing from our copy, so we rerun
# the experiments in simulation, with two controllers:
#
# - `proof`: $\nu_{\tilde\xi} = J^T K(\tilde\xi)\tilde\xi$ with $K$ of (55), the controller the
#   proof is about;
# - `printed`: $\nu_{\tilde\xi}$ as (56) prints it (with the $f/D$ slip of notebook 2).
#
# The loop is continuous, with the Pioneer dynamics (29), the compensation (30) and the exact
# target velocity, unless said otherwise.

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (check_scenario, experiment, feature_loop, kinematic, numbers, paper,
                        simulate, summary, symbols, verdict_table)

# %%
def sci(x, digits=3):
    """x in LaTeX scientific notation: 1.23 \\times 10^{-4}."""
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return mantissa if int(exponent) == 0 else rf"{mantissa}\times 10^{{{int(exponent)}}}"


# %% [markdown]
# ## Step 1: the gain matrix (55) far from the goal and at it
# $K$ of (55) divides each gain by the size of the error it acts on and by the features
# $x_m$, $d_m$:

# %%
display(Math(r"K(\tilde\xi) = " + sp.latex(paper.K_55) + r"\quad (55)"))
values = kinematic.numbers(paper.K_55.free_symbols, numbers.PAPER_GAINS)
start = experiment(1)
xi0 = simulate(start.with_(duration=0.1)).signals["xi_tilde"][0]
rows = []
for label, error in (("at the start of experiment 1", xi0), ("at the goal", (0.0, 0.0))):
    point = {symbols.e1: error[0], symbols.e2: error[1], symbols.x_m: error[0] + 0.0,
             symbols.d_m: error[1] + 270.0}                    # xi = xi~ + xi_d, xi_d = (0, 270)
    K = paper.K_55.subs(values).subs(point)
    display(Math(rf"K \text{{ {label}, }} \tilde\xi = ({error[0]:.1f}, {error[1]:.1f})\ \mathrm{{px}}:"
                 rf"\quad \mathrm{{diag}}\,K = ({sci(float(K[0, 0]))},\ {sci(float(K[1, 1]))})"))

# %% [markdown]
# ## Step 2: the loop linearised at the goal
# Near the goal the feature loop is $\dot{\tilde\xi} \approx A\tilde\xi$. Its eigenvalues set
# the speed of convergence. The plant $\dot\xi = J\mu$ is an integrator, so a command held over a
# sampling period $T_s$ (a zero-order hold) gives the forward-Euler map
# $\tilde\xi_{k+1} \approx (I + T_s A)\tilde\xi_k$. For real eigenvalues, stability needs
# $|\lambda| T_s < 2$:

# %%
for variant in ("proof", "printed"):
    A, _ = feature_loop(experiment(1).with_(controller={"variant": variant}))
    lam = np.linalg.eigvals(A)
    fastest = float(np.max(np.abs(lam)))
    shown = [f"{v.real:.4g}" if v.imag == 0 else f"{v:.4g}" for v in lam]
    display(Math(rf"\text{{{variant}}}:\ \lambda(A) = " + ",\\ ".join(shown)
                 + rf"\ \mathrm{{s^{{-1}}}},\qquad T_s < 2/|\lambda|_{{max}} = "
                 rf"{1e3 * 2 / fastest:.4g}\ \mathrm{{ms}}"))

# %% [markdown]
# ## The three experiments: setup, verdicts and figures
# The check `conv.error` asks that $|\tilde\xi_i| \le 1$ px at the end of the run. For each
# experiment: its setup (read from `pv.experiment(n)`: the paper's values and our choices where
# the paper gives none), then for each controller the verdict and the paper's four kinds of
# figure. These are feature errors (the paper's Figs. 7, 11, 15), commands (8, 12, 16),
# trajectories (9, 13, 17) and relative posture (10, 14, 18).

# %%
from IPython.display import Markdown

from pvs_verify import run_figures
from pvs_verify import show_figure

ALT = {"feature_errors": "the feature errors xi~1 and xi~2 in px over time",
       "commands": "the commands v in m/s and omega in rad/s over time",
       "trajectories": "the paths of the robot and the target in the world plane, in m",
       "relative_posture": "the distance d in m and the bearing phi in degrees over time"}


def setup(number):
    """The experiment's setup as a table, from its Scenario."""
    s = experiment(number)
    t, r, c = s.target, s.robot, s.controller
    rows = [("robot pose at t = 0", f"({r.pose[0]:g} m, {r.pose[1]:g} m), heading "
             f"{np.degrees(r.pose[2]):g}°"),
            ("target at t = 0", f"({t.position[0]:g}, {t.position[1]:g}) m"),
            ("target velocity", f"({t.velocity[0]:g}, {t.velocity[1]:g}) m/s"
             + (f" plus a lateral sinusoid of {t.amplitude:g} m, period {t.period:g} s"
                if t.amplitude else "")),
            ("desired features $\\xi_d$", f"({c.xi_d[0]:g}, {c.xi_d[1]:g}) px"),
            ("camera", f"f = {s.camera.f:g} px, D = {s.camera.D:g} m, image "
             f"{s.camera.image_width:g} px wide"),
            ("robot dynamics", f"{r.dynamics.value}, parameters {r.parameters}"),
            ("target velocity used", s.estimator.kind.value),
            ("loop", f"{s.simulation.mode.value}, {s.duration:g} s")]
    display(Markdown("| experiment %d | |\n|---|---|\n" % number
                     + "\n".join(f"| {k} | {v} |" for k, v in rows)))


def run(number, variant):
    """One experiment with one controller: its end, its verdict, its four figures."""
    s = experiment(number).with_(controller={"variant": variant})
    result = simulate(s)
    info = summary(result)
    display(Math(rf"\text{{experiment {number}, {variant}: {info['message']} at }} t = "
                 rf"{info['t_end']:.1f}\ \mathrm{{s}},\ \tilde\xi(t_{{end}}) = "
                 rf"({info['final_error'][0]:.1f}, {info['final_error'][1]:.1f})\ \mathrm{{px}}"))
    display(verdict_table(check_scenario(s, ["conv.error"]), details=("certified",)))
    for name, fig in run_figures(result).items():
        show_figure(fig, alt=f"Experiment {number}, {variant} controller: {ALT[name]}.")


# %% [markdown]
# ### Experiment 1: a static target
# The target stands still ahead and to the left of the robot. With the proof's controller the
# bearing gain of (55) is small while $|\tilde\xi_1|$ is large (Step 1). The commands show the
# robot creeping forward at about 1.5 cm/s and turning slightly to the right, away from the
# target ($\omega < 0$). So the bearing grows as the robot approaches, and the run ends when the
# target leaves the field of view ($|x_m|$ reaches half the image width) before the goal is
# reached. The printed (56) reaches the goal.

# %%
setup(1)
run(1, "proof")

# %%
run(1, "printed")

# %% [markdown]
# ### Experiment 2: a target moving along a straight line
# The target moves at constant velocity. The proof's controller follows it and keeps it in
# view, but about 150 px of bearing error are left at the end: the exact value is in the line
# above the verdict. The printed (56) converges to the goal and keeps it.

# %%
setup(2)
run(2, "proof")

# %%
run(2, "printed")

# %% [markdown]
# ### Experiment 3: a target on a curved path
# The target's speed and heading vary. As in experiment 2, the proof's controller keeps the
# target in view with about 160 px of bearing error left, and the printed (56) converges. The
# varying target velocity does not change the picture, because it is fed forward exactly here.

# %%
setup(3)
run(3, "proof")

# %%
run(3, "printed")

# %% [markdown]
# ## Worked: the printed controller at camera rate
# The fastest eigenvalue of the printed controller allows a control period below a
# millisecond; a camera at 30 fps with control at 10 Hz gives 100 ms. In the sampled loop the
# feature error of experiment 1 grows instead of decaying:

# %%
continuous = simulate(experiment(1).with_(controller={"variant": "printed"}))
sampled_scenario = experiment(1).with_(controller={"variant": "printed"},
                                       simulation={"mode": "sampled"})
sampled = simulate(sampled_scenario)
control_hz = 1 / sampled_scenario.controller.period
camera_fps = 1 / sampled_scenario.camera.period
display(Math(rf"\text{{sampled, control at {control_hz:.0f} Hz, camera at {camera_fps:.0f} fps: "
             + summary(sampled)["message"] + rf" at }} t = {sampled.t[-1]:.2f}\ \mathrm{{s}}"))
fig, ax = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True, layout="constrained")
for k, name in enumerate((r"$\tilde\xi_1 = x_m - x_{m,d}$ [px]", r"$\tilde\xi_2 = d_m - d_{m,d}$ [px]")):
    ax[k].plot(continuous.t, continuous.signals["xi_tilde"][:, k], label="continuous")
    ax[k].plot(sampled.t, sampled.signals["xi_tilde"][:, k], ".-", ms=3,
               label=f"sampled: control at {control_hz:.0f} Hz; dots: camera frames, "
                     f"{camera_fps:.0f} fps")
    ax[k].set_ylabel(name)
ax[0].set_xlim(0, max(3.0, 1.5 * sampled.t[-1]))
ax[0].legend(fontsize=8)
ax[1].set_xlabel("t [s]")
show_figure(fig, alt=f"The feature errors of experiment 1 with the printed controller: the "
            f"continuous loop converges, the loop sampled with control at {control_hz:.0f} Hz "
            f"grows and diverges within {sampled.t[-1]:.2f} s.")

# %% [markdown]
# ## What we found
# With the paper's gains the proof's controller does not reach the objective. With
# $\xi_{d1} = 0$, $x_m = \tilde\xi_1$, so $K_{11}$ of (55) falls like $1/|\tilde\xi_1|^3$ and the
# bearing term $K_{11}\tilde\xi_1$ like $1/\tilde\xi_1^2$ far from the goal. So 148-158 px of
# bearing error are left after 60 s, and in experiment 1 the target leaves the view. Near the goal the
# proof's loop is slow but well behaved (eigenvalues about -1.2 and -1.3 1/s). The printed
# (56) converges in the continuous loop, but its fastest eigenvalue at the goal is about
# -5042 1/s: it would need a control period below 0.4 ms. Sampled with control at 10 Hz (our
# choice, with the camera at 30 fps), the target leaves the view within a fraction of a second.
# Neither controller reproduces the experiments the paper reports with the gains it prints.
