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
# # 3. Dynamic compensation (Sections 4.4-4.5)
#
# The kinematic controller of notebook 2 computes a velocity reference $\mu_{ref}$; the robot
# follows it only through its own dynamics. The paper models the Pioneer's velocity dynamics as
#
# $$H\dot\mu + C(\mu)\mu + F(\mu)\mu = \mu_r \quad (29)$$
#
# with $\mu = [v, \omega]^T$ the linear and angular velocity and $\mu_r$ the velocity command the
# robot's low-level controller receives, and compensates them by
#
# $$\mu_r = H\dot\mu_{ref} + C(\mu)\mu_{ref} + F(\mu)\mu_{ref} - T(\tilde\mu),\qquad
#   T(\tilde\mu) = \begin{bmatrix} l_v\tanh(k_v\tilde v/l_v) \\ l_\omega\tanh(k_\omega\tilde\omega/l_\omega)\end{bmatrix}
#   \quad (30), (32)$$
#
# with $\tilde\mu = \mu - \mu_{ref}$. It claims the closed loop
# $H\dot{\tilde\mu} + C\tilde\mu + F\tilde\mu = -T(\tilde\mu)$ (33), the Lyapunov function
# $V = \tfrac12\tilde\mu^T H\tilde\mu$ (34) with
# $\dot V = -\tilde\mu^T C\tilde\mu - \tilde\mu^T F\tilde\mu - \tilde\mu^T T(\tilde\mu)$ (35), and,
# for the cascade with the kinematic loop,
#
# $$\lambda_{min}(K_c)\|\nu_{\tilde\xi}\|^2_{2T} \le V(0) + \|\nu_{\tilde\xi}\|_{2T}\|\tilde\mu\|_{2T} \quad (43).$$
#
# Each step below is derived by `pv.dynamics` and compared with the printed form (`pv.paper`).

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (check_scenario, dynamics, experiment, inequality_figure, numbers, paper,
                        symbolic_verdicts, symbols, trajectory_sides, verdict_table)

from pvs_verify import show_figure

v, omega, th = symbols.v, symbols.omega, symbols.th

# %% [markdown]
# ## The control system as a passive interconnection (the paper's Figs. 4-5)
# The kinematic loop of notebook 2 (Fig. 4) joins two blocks. One is the vision system with the
# passive output $\nu_{\tilde\xi}$: $(\mu + J^{-1}J_T v_T) \to \nu_{\tilde\xi}$ is passive, (22).
# The other is the controller (23): $\nu_{\tilde\xi} \to -(\mu + J^{-1}J_T v_T)$ is strictly
# input passive, (25). With the dynamics (Fig. 5), the controller's $\mu_{ref}$ goes to the
# compensation (30)-(32), which drives the robot (29). The robot's $\mu$ differs from
# $\mu_{ref}$ by $\tilde\mu$, and $-T(\tilde\mu) \to \tilde\mu$ is strictly output passive, (37).
# These are the paper's claims, checked elsewhere. (22) needs (19) to define a function of
# $\tilde\xi$, which fails for $K$ of (55) (notebook 2). (37) needs $F > 0$, a condition on the
# speed (Step 2 below).

# %%
def block_diagram():
    from matplotlib.patches import FancyBboxPatch

    fig, ax = plt.subplots(figsize=(11, 4.8), layout="constrained")
    boxes = {   # centre x, centre y, half width, text
        "sum": (0.4, 3.0, 0.55, r"$\Sigma$" + "\n" + r"$\tilde\xi = \xi - \xi_d$"),
        "nu": (2.3, 3.0, 1.0, "passive output (21)\n"
               + r"$\nu_{\tilde\xi} = J^T K(\tilde\xi)\,\tilde\xi$"),
        "ctrl": (5.0, 3.0, 1.2, "kinematic controller (23)\n"
                 + r"$\mu_{ref} = -K_c\nu_{\tilde\xi} - J^{-1}J_T v_T$"),
        "comp": (8.2, 3.0, 1.45, "dynamic compensation (30)-(32)\n"
                 + r"$\mu_r = H\dot\mu_{ref} + C\mu_{ref} + F\mu_{ref} - T(\tilde\mu)$"),
        "robot": (8.2, 1.3, 1.3, "robot dynamics (29)\n"
                  + r"$H\dot\mu + C(\mu)\mu + F(\mu)\mu = \mu_r$"),
        "vision": (2.3, 0.4, 1.0, "vision system (14)\n" + r"$\dot\xi = J\mu + J_T v_T$"),
    }
    for name, (x, y, w, text) in boxes.items():
        ax.add_patch(FancyBboxPatch((x - w, y - 0.4), 2 * w, 0.8, boxstyle="round,pad=0.04",
                                    fc="white" if name == "sum" else "#eef3fb", ec="0.25"))
        ax.text(x, y, text, ha="center", va="center", fontsize=8)

    def arrow(a, b, text="", at=None):
        ax.annotate("", b, a, arrowprops=dict(arrowstyle="->", lw=1.2, color="0.15"))
        if text:
            x, y = at or ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2 + 0.12)
            ax.text(x, y, text, ha="center", fontsize=9)

    arrow((-0.75, 3.0), (-0.2, 3.0), r"$\xi_d$", at=(-0.5, 3.12))
    arrow((1.0, 3.0), (1.25, 3.0))
    arrow((3.35, 3.0), (3.75, 3.0), r"$\nu_{\tilde\xi}$", at=(3.55, 3.12))
    arrow((6.25, 3.0), (6.7, 3.0), r"$\mu_{ref}$", at=(6.47, 3.12))
    arrow((8.2, 2.56), (8.2, 1.74), r"$\mu_r$", at=(8.45, 2.1))
    arrow((8.2, 0.86), (8.2, 0.4))
    arrow((8.2, 0.4), (3.35, 0.4), r"$\mu$", at=(5.8, 0.52))
    arrow((1.25, 0.4), (0.4, 0.4), r"$\xi$", at=(0.8, 0.52))
    arrow((0.4, 0.4), (0.4, 2.56))
    arrow((9.55, 1.3), (10.1, 1.3))
    ax.text(10.15, 1.3, r"$\tilde\mu = \mu - \mu_{ref}$" + "\nback to (30)", fontsize=8,
            va="center")
    arrow((2.3, -0.55), (2.3, -0.04), r"$v_T$ (the target's motion)", at=(3.4, -0.5))
    arrow((5.0, 4.3), (5.0, 3.44), r"$v_T$, or its estimate $\hat v_T$", at=(6.3, 4.05))
    # the passive maps of Sections 4.2 and 4.5
    for (x0, y0, x1, y1), label, where in (
            ((1.15, -0.1, 3.45, 3.55), "passive (22)", "below"),
            ((3.65, 2.45, 6.35, 3.55), "strictly input passive (25)", "above"),
            ((6.6, 0.75, 9.8, 3.55), "strictly output passive (37)", "above")):
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", ec="C1",
                                   lw=0.9))
        ax.text(x0 + 0.05, y1 + 0.05 if where == "above" else y0 - 0.05, label, color="C1",
                fontsize=8, va="bottom" if where == "above" else "top")
    ax.set_xlim(-0.9, 11.6)
    ax.set_ylim(-0.8, 4.4)
    ax.set_axis_off()
    return fig


show_figure(block_diagram(), alt=(
    "Block diagram of the control system with dynamic compensation. Forward path: the summing "
    "junction forms xi~ = xi - xi_d; the passive output (21) nu = J^T K(xi~) xi~; the kinematic "
    "controller (23) mu_ref = -Kc nu - J^-1 J_T v_T; the dynamic compensation (30)-(32) "
    "mu_r = H mu_ref_dot + C mu_ref + F mu_ref - T(mu~); the robot dynamics (29) giving mu. "
    "Feedback path: the vision system (14) xi_dot = J mu + J_T v_T returns the features xi, and "
    "the velocity error mu~ = mu - mu_ref returns to the compensation. The target's velocity v_T "
    "enters the vision system and, exact or estimated, the controller. Dashed boxes mark the "
    "passive map of (22), the strictly input passive controller of (25) and the strictly "
    "output passive velocity loop of (37)."))
mu_t1, mu_t2 = symbols.mu_t1, symbols.mu_t2
kv, lv = symbols.kv, symbols.lv
mu_tilde = sp.Matrix([mu_t1, mu_t2])

# %% [markdown]
# ## Step 1, (29): the matrices from the identified model
# The paper's reference [21] identifies the Pioneer as two scalar equations with parameters
# $\theta_1 \dots \theta_6$:

# %%
display(Math(r"\begin{bmatrix}\dot v \\ \dot\omega\end{bmatrix} = "
             + sp.latex(paper.scalar_model_29 + sp.Matrix([dynamics.v_r / th[0],
                                                           dynamics.w_r / th[1]]))))

# %% [markdown]
# Multiplying by $H = \mathrm{diag}(\theta_1, \theta_2)$ and splitting the drift into a part
# skew in $(v, \omega)$ (that is $C$) and the rest (that is $F$) gives, derived and printed:

# %%
H, C, F = dynamics.model_matrices()
display(Math(r"H = " + sp.latex(H) + r",\quad C(\mu)_{derived} = " + sp.latex(C)
             + r",\quad F(\mu)_{derived} = " + sp.latex(F)))
display(Math(r"C(\mu)_{printed} = " + sp.latex(paper.C_29) + r",\quad F(\mu)_{printed} = "
             + sp.latex(paper.F_29)))
display(verdict_table(symbolic_verdicts(["dynamics.model"])))

# %% [markdown]
# ## Step 2: $C$ is skew, $F$ is positive definite only on a range of speeds
# $\tilde\mu^T C\tilde\mu = 0$ for every $\tilde\mu$ because $C + C^T = 0$:

# %%
display(Math(r"C + C^T = " + sp.latex(C + C.T) + r",\qquad \tilde\mu^T C \tilde\mu = "
             + sp.latex(sp.expand((mu_tilde.T * C * mu_tilde)[0, 0]))))

# %% [markdown]
# $F$ is diagonal; its second entry depends on the speed $v$, so $F > 0$ is a condition on $v$.
# With the two identified parameter sets:

# %%
speed = np.linspace(-20, 20, 801)
fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
for name, values in numbers.PIONEER_PARAMETERS.items():
    F22 = sp.lambdify(v, F[1, 1].subs(dict(zip(th, values))))
    ax.plot(speed, F22(speed) * np.ones_like(speed), label=f"{name}: $F_{{22}}(v)$")
    F22_expr = F[1, 1].subs(dict(zip(th, values)))
    region = sp.solve_univariate_inequality(F22_expr > 0, v, relational=False)
    display(Math(rf"\text{{{name}}}:\ F_{{22}} = {sp.latex(F22_expr)} > 0 \iff v \in "
                 + sp.latex(region.evalf(4)) + r"\ \mathrm{m/s}"))
ax.axhline(0, color="k", lw=0.8)
ax.axvspan(-numbers.PIONEER_MAX_SPEED, numbers.PIONEER_MAX_SPEED, color="C2", alpha=0.15,
           label="the robot's speeds, |v| <= 1.2 m/s")
ax.set_xlabel("speed v [m/s]")
ax.set_ylabel(r"$F_{22}(v)$ [1] ($\theta$ of [21])")
ax.legend(fontsize=8)
show_figure(fig, alt="F_22(v) over the speed v from -20 to 20 m/s for the two identified "
            "Pioneer parameter sets, with zero and the robot's speeds |v| <= 1.2 m/s shaded: "
            "both are positive on the robot's speeds; the set without the laser crosses zero "
            "near 14.9 m/s.")
display(verdict_table(symbolic_verdicts(["dynamics.C_skew", "dynamics.F_pd"]),
                      details=("condition", "parameter_sets")))

# %% [markdown]
# ## Step 3, (30) into (29) gives (33)
# Substitute the compensation law for $\mu_r$ and write $\mu = \tilde\mu + \mu_{ref}$. The terms
# without $\tilde\mu$ cancel: $H\dot\mu_{ref}$, $C(\mu)\mu_{ref}$ and $F(\mu)\mu_{ref}$ of (30)
# against those of (29). What is left is $-C(\mu)\tilde\mu - F(\mu)\tilde\mu - T(\tilde\mu)$,
# linear in $\tilde\mu$ apart from $T$. $v_{ref}$ and $\omega_{ref}$ remain in it, because $C$
# and $F$ are evaluated at $\mu = \tilde\mu + \mu_{ref}$. Every term vanishes at
# $\tilde\mu = 0$, and the result equals the printed (33):

# %%
mu_ref = sp.Matrix(sp.symbols("v_ref omega_ref", real=True))
mu_ref_dot = sp.Matrix(sp.symbols(r"\dot{v}_{ref} \dot{\omega}_{ref}", real=True))
mu = sp.Matrix([v, omega])
law = dynamics.compensation_law(mu_ref, mu_ref_dot)
display(Math(r"\mu_r = " + sp.latex(law)))
H_mu_tilde_dot = (law - C * mu - F * mu - H * mu_ref_dot).applyfunc(sp.expand)
as_error = H_mu_tilde_dot.subs({v: mu_t1 + mu_ref[0], omega: mu_t2 + mu_ref[1]})
display(Math(r"H\dot{\tilde\mu} = \mu_r - C\mu - F\mu - H\dot\mu_{ref} = "
             + sp.latex(as_error.applyfunc(sp.expand))))
display(Math(r"\text{printed (33): } H\dot{\tilde\mu} = " + sp.latex(
    paper.closed_loop_33(mu_tilde).subs({v: mu_t1 + mu_ref[0],
                                         omega: mu_t2 + mu_ref[1]}).applyfunc(sp.expand))))
display(Math(r"H\dot{\tilde\mu}\big|_{\tilde\mu = 0} = " + sp.latex(
    as_error.subs({mu_t1: 0, mu_t2: 0}).applyfunc(sp.simplify))))
display(verdict_table(symbolic_verdicts(["dynamics.closed_loop"]), details=("note",)))

# %% [markdown]
# ## Step 4, (34)-(35): the Lyapunov function along (33)
# $\dot V = \tilde\mu^T H\dot{\tilde\mu}$ ($H$ is constant); with (33), and the $C$ term gone
# by Step 2:

# %%
Vdot = sp.expand((mu_tilde.T * paper.closed_loop_33(mu_tilde))[0, 0])
display(Math(r"\dot V = \tilde\mu^T H \dot{\tilde\mu} = " + sp.latex(Vdot)))
display(verdict_table(symbolic_verdicts(["dynamics.Vdot"]), details=("condition",)))

# %% [markdown]
# ## Step 5: the sector of $T$, and where the argument breaks
# The robustness argument (36)-(40) needs $\tilde\mu^T T(\tilde\mu) \ge \lambda_{min}(K_T)
# \|\tilde\mu\|^2$ with a constant $K_T > 0$. For one component the ratio is

# %%
x = sp.Symbol(r"\tilde{v}", real=True)
ratio_expr = sp.simplify(paper.T_32[0].subs(mu_t1, x) / x)
display(Math(r"\frac{\tilde v\, T_1(\tilde v)}{\tilde v^2} = " + sp.latex(ratio_expr)
             + r"\ \xrightarrow[\ |\tilde v| \to \infty\ ]{}\ 0"))

# %% [markdown]
# **Worked counterexample.** Suppose a sector gain $K_{T,1} = 0.005$ held globally, with
# the paper's $l_v = 0.01$, $k_v = 0.05$. At $\tilde v = 3$ m/s the ratio is already below it.
# Since the ratio tends to 0 (above), no constant $K_T > 0$ serves all velocity errors. One
# exists only on a bounded set $|\tilde v| \le X$, with $K_T = l_v\tanh(k_v X / l_v)/X$:

# %%
gains = {lv: numbers.PAPER_COMPENSATION["l_v"], kv: numbers.PAPER_COMPENSATION["k_v"]}
ratio = sp.lambdify(x, ratio_expr.subs(gains))
display(Math(rf"\left.\frac{{\tilde v T_1}}{{\tilde v^2}}\right|_{{\tilde v = 3}} = "
             rf"{float(ratio(3.0)):.4f} < 0.005"))
v_err = np.linspace(-4, 4, 801)
v_err = v_err[v_err != 0]
fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
ax.plot(v_err, ratio(v_err), label=r"$\tilde v T_1(\tilde v) / \tilde v^2$")
ax.axhline(0.005, color="C3", ls="--", lw=0.8, label="a would-be global sector gain 0.005")
ax.set_xlabel(r"velocity error $\tilde v$ [m/s]")
ax.set_ylabel("sector ratio [1]")
ax.legend(fontsize=8)
show_figure(fig, alt="The sector ratio v~ T_1(v~) / v~^2 over the velocity error from -4 to 4 "
            "m/s with the paper's l_v and k_v: 0.05 at v~ = 0, falling towards 0 for large "
            "errors, below the would-be global sector gain 0.005 beyond about 2 m/s.")
display(verdict_table(symbolic_verdicts(["dynamics.T_sector"]), details=("condition",)))

# %% [markdown]
# ## (43) along experiment 3 with the Pioneer dynamics
# Numerically, along the closed loop with the identified dynamics and the compensation (30):
# the left side of (43) stays below its right side, and the velocity error $\tilde\mu$ that
# couples the two loops stays small.

# %%
s = experiment(3)
display(verdict_table(check_scenario(s, ["ineq.43"]), details=("worst_time", "minimum")))
result, V0, sides, _ = trajectory_sides(s, "dynamic")
lhs, rhs = sides["ineq.43"]
fig43 = inequality_figure(
    result.t, lhs, rhs, f"(43): experiment 3, proof variant, V(0) = {V0:.3e} px$^{{-2}}$",
    labels=(r"$\lambda_{min}(K_c)\,\|\nu\|^2_{2T}$",
            r"$V(0) + \|\nu\|_{2T}\,\|\tilde\mu\|_{2T}$"),
    ylabel=r"both sides [px$^{-2}$] ($\omega$ entry; SI numbers)")
show_figure(fig43, alt="Both sides of (43) over T along experiment 3 with the Pioneer dynamics "
            "and the compensation: the left side stays below the right side.")
fig, ax = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True, layout="constrained")
ax[0].plot(result.t, result.mu[:, 0] - result.mu_ref[:, 0])
ax[0].set_ylabel(r"$\tilde v = v - v_{ref}$ [m/s]")
ax[1].plot(result.t, result.mu[:, 1] - result.mu_ref[:, 1], color="C1")
ax[1].set_ylabel(r"$\tilde\omega = \omega - \omega_{ref}$ [rad/s]")
ax[1].set_xlabel("t [s]")
show_figure(fig, alt="The velocity errors v - v_ref in m/s and omega - omega_ref in rad/s "
            "over time along experiment 3: both start away from zero (the robot starts at rest) "
            "and vanish within about a second.")

# %% [markdown]
# ## What we found
# $H$, $C$ and $F$ of (29) are right: they reproduce the scalar model of [21], and $C$ is skew,
# so it drops out of $\dot V$. Two of the paper's unconditional statements hold only under
# conditions it does not state. $F > 0$ depends on the speed: for the set identified without
# the laser it ends at $v = 14.9$ m/s, far beyond the robot's 1.2 m/s, so it holds in practice.
# The saturating $T$ of (32) has a sector gain only on bounded velocity errors: the ratio
# $\tilde v T_1/\tilde v^2$ falls to 0, so (36)-(40) need $\tilde\mu$ bounded first (which (36)
# supplies). The closed loop (33) and $\dot V$ (35) follow from (29)-(30) as printed (reading
# (30)'s $H\dot r^c_{ref}$ as $H\dot\mu^c_{ref}$), and (43) holds along experiment 3.
