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
# # 2. Passivity of the vision system and the kinematic controller (Sections 4.1-4.3)
#
# The proof takes the storage function
#
# $$V = \int_0^{\tilde\xi} \eta^T K(\eta)\, d\eta \quad (19)$$
#
# with $K(\tilde\xi)$ of (55), defines $\nu_{\tilde\xi} = J^T K(\tilde\xi)\tilde\xi$ (21), and
# concludes the passivity inequality
#
# $$\int_0^T \nu_{\tilde\xi}^T(\mu + J^{-1}J_T v_T)\,dt \ge -V(0) \quad (22)$$
#
# and, with the control law (23) $\mu_{ref} = -K_c\nu_{\tilde\xi} - J^{-1}J_T v_T$, the bound
#
# $$\int_0^T \|\nu_{\tilde\xi}\|^2 dt \le V(0)/\lambda_{min}(K_c) \quad (26).$$

# %%
import matplotlib.pyplot as plt
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (Scenario, check_scenario, experiment, inequality_figure, kinematic,
                        paper, random_scenario, symbolic_verdicts, trajectory_sides,
                        verdict_table)
from pvs_verify import show_figure

# %% [markdown]
# ## The units of each side
# $\xi$, $\tilde\xi$, $x_m$, $d_m$ and $f$ are in px, $D$ and $d$ in m, $\mu = (v, \omega)$ in
# (m/s, rad/s). In (55), $a_1$ is added to $|\tilde\xi_1|$ and $b_1$ to $d_m$, so both are in px,
# and $c_1$ is added to $x_m^2$, so it is in px$^2$; likewise $a_2$ is in px, $b_2$ in px$^2$ and
# $c_2$ in px. The paper gives no unit for $k_1, k_2$. Taken as pure numbers, both entries of
# $K$ are in px$^{-4}$. Then, by the formulas:
#
# | quantity | from | unit |
# |---|---|---|
# | $J$ | (16): $\dot\xi = J\mu$ | px/m (first column), px/rad (second) |
# | $V$ | (19): $\int \eta^T K\,d\eta$ | px$^{-2}$ |
# | $\nu_{\tilde\xi} = J^T K\tilde\xi$ | (21) | (px$^{-2}$/m, px$^{-2}$/rad) |
# | supply $\nu^T(\mu + J^{-1}J_T v_T)$ | (22) | px$^{-2}$/s: its integral and $V(0)$ are both px$^{-2}$ |
# | $K_c$ | (23): $K_c\nu$ is a velocity | diag(m$^2$ px$^2$/s, rad$^2$ px$^2$/s) |
# | $\|\nu\|^2$ | (26) | adds px$^{-4}$/m$^2$ to px$^{-4}$/rad$^2$ |
#
# So (22) is consistent in its units. (26) adds the squares of two entries in different units
# and takes $\lambda_{min}$ of a $K_c$ whose entries differ in units, m$^2$ against rad$^2$.
# Entry by entry it is consistent: each term of $\nu^T K_c\nu$ is px$^{-2}$/s. As one inequality
# it holds for the numbers in SI units, which is how the paper and this package use it. The axes
# below give the unit of the $\omega$ entry (rad taken as 1).

# %% [markdown]
# ## The derivation, step by step
# Throughout, $\tilde\xi = \xi - \xi_d$ with $\xi_d$ constant, so $\dot{\tilde\xi} = \dot\xi$, and
# the features in $K$ are $x_m = \tilde\xi_1 + \xi_{d1}$, $d_m = \tilde\xi_2 + \xi_{d2}$.
#
# **Step 1, (19)-(20).** If (19) defines a function $V(\tilde\xi)$, its time derivative is the
# integrand at the end point times $\dot{\tilde\xi}$, and with the model (14):
#
# $$\dot V = \tilde\xi^T K(\tilde\xi)\dot{\tilde\xi} = \tilde\xi^T K (J\mu + J_T v_T).$$
#
# That "if" is the point of the next section.
#
# **Step 2, (21)-(22).** Factoring $J$ out, $\dot V = (J^T K\tilde\xi)^T(\mu + J^{-1}J_T v_T) =
# \nu_{\tilde\xi}^T(\mu + J^{-1}J_T v_T)$, so $\nu_{\tilde\xi} = J^T K\tilde\xi$ is the passive
# output, and integrating from 0 to $T$ with $V(T) \ge 0$ gives (22). With the derived $J$ and
# $K$ of (55):

# %%
nu = kinematic.passivity_output()
display(Math(r"\nu_{\tilde\xi} = J^T K(\tilde\xi)\,\tilde\xi = " + sp.latex(nu)))
display(verdict_table(symbolic_verdicts(["kinematic.passivity_identity", "kinematic.v_printed"]),
                      details=("difference",)))

# %% [markdown]
# **Step 3, (23)-(24).** With perfect velocity tracking $\mu = \mu_{ref}$ and the law (23),
# $\mu_{ref} = -K_c\nu_{\tilde\xi} - J^{-1}J_T v_T$, the target's motion cancels and the supply of
# (22) becomes $-\nu^T K_c\nu$. The closed loop in the features:

# %%
nu_sym = sp.Matrix(sp.symbols("nu_1 nu_2", real=True))
display(Math(r"\mu_{ref} = " + sp.latex(kinematic.kinematic_law(nu_sym))))
display(Math(r"\dot{\tilde\xi} = J\mu_{ref} + J_T v_T = "
             + sp.latex(kinematic.closed_loop_error_rate(nu_sym))))
display(verdict_table(symbolic_verdicts(["kinematic.closed_loop"])))

# %% [markdown]
# **Step 4, (25)-(26).** Then $\dot V = -\nu^T K_c\nu \le -\lambda_{min}(K_c)\|\nu\|^2$, and
# integrating, $\lambda_{min}(K_c)\int_0^T\|\nu\|^2 dt \le V(0) - V(T) \le V(0)$, which is (26).
# It bounds $\nu$, not $\tilde\xi$. $\nu \in L_2$ alone does not give $\nu \to 0$ (a
# square-integrable signal can have ever narrower spikes). Barbalat's lemma, as the paper uses
# it for (27), needs $\nu$ uniformly continuous: $\nu \in L_2 \cap L_\infty$ and
# $\dot\nu \in L_\infty$ give $\nu \to 0$. The paper gets $\nu \in L_\infty$ from the
# design of $K$ and $\dot\nu \in L_\infty$ from bounded robot velocities, (23). Then the error
# goes to zero only if $\nu \to 0$ forces it, (28). The two checks below: $\nu = 0$ only at
# $\tilde\xi = 0$, and $\nu$ bounded. That $\dot\nu$ is bounded is the paper's premise,
# not checked here:

# %%
display(verdict_table(symbolic_verdicts(["kinematic.v_zero_implies_error_zero",
                                         "kinematic.v_bounded"]),
                      details=("condition", "counterexample")))

# %% [markdown]
# ## Is (19) a storage function?
# Everything above rests on $V$ being a function of $\tilde\xi$ alone:

# %%
display(verdict_table(symbolic_verdicts(["kinematic.storage"]),
                      details=("counterexample", "corrected")))

# %% [markdown]
# The integrand of (19) is an exact form only if its curl
# $\partial(K_{11}\eta_1)/\partial\eta_2 - \partial(K_{22}\eta_2)/\partial\eta_1$ vanishes. For
# $K$ of (55) it does not, because $K_{11}$ depends on $d_m$ and $K_{22}$ on $x_m$, so $V$
# depends on the path. Freezing the features in $K$ at the goal repairs it:

# %%
curl = kinematic.storage_curl(paper.K_55)
display(Math(r"\text{curl with } K \text{ of (55)} = " + sp.latex(curl)))
display(Math(r"\text{curl with the repaired } K = "
             + sp.latex(kinematic.storage_curl(kinematic.repaired_gain_matrix()))))

# %% [markdown]
# ### Worked: two integration paths of (19), two values of $V$
# Take $\tilde\xi = (60, -40)$ px with the paper's gains and $\xi_d = (0, 270)$ px, and integrate
# $\eta^T K(\eta)\,d\eta$ from 0 along two polygonal paths: first along $\tilde\xi_1$ then
# $\tilde\xi_2$, and the reverse. For a storage function both would be $V(\tilde\xi)$.

# %%
import numpy as np

from pvs_verify import numbers, symbols

values = kinematic.numbers(paper.K_55.free_symbols | {symbols.xd1, symbols.xd2, symbols.f,
                                                      symbols.D},
                           {**numbers.PAPER_GAINS, **kinematic.PAPER_NUMBERS})
end = (60.0, -40.0)
paths = {r"$\tilde\xi_1$ first": [(end[0], 0.0)], r"$\tilde\xi_2$ first": [(0.0, end[1])],
         r"$\mathrm{the\ straight\ segment}$": []}
V = {name: float(kinematic.storage_line_integral(paper.K_55, end, via, values))
     for name, via in paths.items()}
for name, value in V.items():
    mantissa, exponent = f"{value:.6e}".split("e")
    display(Math(r"V \text{ along }" + name.replace("$", "").replace(" first", r"\text{ first}")
                 + rf" = {mantissa}\times 10^{{{int(exponent)}}}"))
scale = np.linspace(0.05, 1.0, 20)
fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
for name, via in paths.items():
    ax.plot(scale * end[0], [float(kinematic.storage_line_integral(
        paper.K_55, (k * end[0], k * end[1]), [(k * v[0], k * v[1]) for v in via], values))
        for k in scale], label=name)
ax.set_xlabel(r"end point $\tilde\xi_1$ [px] (with $\tilde\xi_2 = -\tilde\xi_1 \cdot 2/3$)")
ax.set_ylabel(r"V at the end point [px$^{-2}$]")
ax.legend(fontsize=8)
show_figure(fig, alt="V of (19) at end points along the ray to (60, -40) px, integrated along "
            "three paths from 0: first along xi~1, first along xi~2, and the straight segment. "
            "The three curves differ and grow apart with the distance, so V depends on the "
            "path.")

# %% [markdown]
# ### Worked: the factor $f/D$ in (56)
# (56) should be $J^T K\tilde\xi$ written out. Entry (1, 0) of the difference, derived minus
# printed, divided by the printed term, is a ratio of $f$ and $D$:

# %%
derived, printed = sp.expand(kinematic.passivity_output()[1]), sp.expand(paper.v_56[1])
display(Math(r"\nu^{derived}_{\tilde\xi,2} - \nu^{(56)}_{\tilde\xi,2} = "
             + sp.latex(sp.factor(derived - printed))))
f, D = symbols.f, symbols.D
ratios = {sp.simplify(a / b) for a in sp.Add.make_args(derived)
          for b in sp.Add.make_args(printed)}
(ratio,) = [r for r in ratios if r != 1 and r.free_symbols <= {f, D}]
display(Math(r"\frac{\text{derived term}}{\text{printed term}} = " + sp.latex(ratio)
             + rf" = \frac{{0.2\ \mathrm{{m}}}}{{850\ \mathrm{{px}}}}"
             + rf" = 1/{float(1 / ratio.subs({f: 850, D: 0.2})):.0f}"))

# %% [markdown]
# ## (22) and (26) along experiment 2 (perfect velocity tracking, exact $v_T$)

# %%
result, V0, sides, lam = trajectory_sides(experiment(2), "kinematic")
UNITS = {"ineq.22": (("-V(0)", r"supply: $\int_0^T \nu^T(\mu + J^{-1}J_T v_T)\,dt$"),
                    r"$V$ and the supply integral [px$^{-2}$]"),
         "ineq.26": ((r"$\int_0^T\|\nu\|^2 dt$", r"$V(0)/\lambda_{min}(K_c)$"),
                    r"$\int\|\nu\|^2dt$ [px$^{-4}$ s] ($\omega$ entry; SI numbers)")}
for claim in ("ineq.22", "ineq.26"):
    lhs, rhs = sides[claim]
    labels, ylabel = UNITS[claim]
    fig = inequality_figure(result.t, lhs, rhs,
                            f"{claim}: experiment 2, proof variant, V(0) = {V0:.3e} px$^{{-2}}$",
                            labels=labels, ylabel=ylabel)
    show_figure(fig, alt=f"Both sides of {claim[5:]} over T along experiment 2 with the proof's "
                f"controller and perfect velocity tracking: the left side stays below the "
                f"right side at every T.")

# %% [markdown]
# ## A trajectory on which (22) fails for the proof's own controller
# Found by `pvs-verify sweep --n 40 --seed 1` (scenario 37): the supply integral falls below
# $-V(0)$. With the repaired $K$ the same scenario satisfies (22).

# %%
s = random_scenario(Scenario(), 1, 37)
for variant in ("proof", "repaired"):
    sc = s.with_(controller={"variant": variant})
    display(verdict_table(check_scenario(sc, ["ineq.22"]), details=("certified",)))
    result, V0, sides, _ = trajectory_sides(sc, "kinematic")
    lhs, rhs = sides["ineq.22"]
    fig = inequality_figure(result.t, lhs, rhs, f"(22), sweep-1-37, {variant}",
                            labels=UNITS["ineq.22"][0], ylabel=UNITS["ineq.22"][1])
    show_figure(fig, alt=f"(22) along scenario sweep-1-37 with the {variant} controller: "
                + ("the supply integral falls below -V(0), so (22) fails."
                   if variant == "proof" else "the supply integral stays above -V(0)."))

# %% [markdown]
# ## A $K$ that keeps both: one weighted norm of $\tilde\xi$
# Freezing $K$ at the goal makes (19) exact but gives up the bound on $\nu_{\tilde\xi}$ that
# the feature denominators of (55) bought. A gain matrix that depends on $\tilde\xi$ only
# through one weighted norm keeps both:
#
# $$K = \frac{k_1}{(a_1 + q)^{3/2}}\,\mathrm{diag}\!\left(\frac{1}{s_1^2}, \frac{1}{s_2^2}\right),
# \qquad q = \left(\frac{\tilde\xi_1}{s_1}\right)^2 + \left(\frac{\tilde\xi_2}{s_2}\right)^2 .$$
#
# Then $\eta^T K(\eta)\,d\eta = \tfrac{k_1}{2}(a_1+q)^{-3/2}\,dq$ is exact, so (19) is
# $V = k_1\,(a_1^{-1/2} - (a_1+q)^{-1/2})$, positive definite. Written in $\tilde\xi$ alone
# ($x_m = \tilde\xi_1 + \xi_{d1}$, $d_m = \tilde\xi_2 + \xi_{d2}$), every term of
# $\nu_{\tilde\xi} = J^T K\tilde\xi$ is a polynomial of degree at most 3 over
# $(a_1+q)^{3/2}$, so with $u_i = \tilde\xi_i/s_i$ and $\rho = |u|$ each term is at most
# $|c|\, s_1^p s_2^q \sup_\rho \rho^{p+q}(a_1+\rho^2)^{-3/2}$, a closed form. This is the
# `radial` structure of `pvs-verify repair`.

# %%
from pvs_verify import STRUCTURES, controller_matrices, controller_verdicts, from_dict
from pvs_verify import symbols as S

radial = from_dict({"controller": STRUCTURES["radial"]})
display(verdict_table(controller_verdicts(radial)))
uc = controller_matrices(radial)
display(Math(r"\text{curl of } \eta^T K \, d\eta = "
             + sp.latex(sp.simplify(kinematic.storage_curl(sp.Matrix(uc.K))))))
bounds, coupled = kinematic.polar_output_bound(sp.Matrix(uc.v_xi))
numbers = {S.k1: 0.25, S.a1: 70.0, S.f: 850.0, S.D: 0.2, S.xd1: 0.0, S.xd2: 270.0}
display(Math(r"|\nu_1| \le " + sp.latex(sp.N(bounds[0].subs(numbers), 4)) + r",\quad |\nu_2| \le "
             + sp.latex(sp.N(bounds[1].subs(numbers), 4))))

# %% [markdown]
# The largest $|\nu_i|$ over all directions at each distance $|\tilde\xi|$ (the paper's $k_1$,
# $a_1$; $s_1 = 100$, $s_2 = 50$ px), against the bound: it grows with the distance and levels
# off (a cubic over the radius cubed tends to a constant along each direction), below the bound
# at every distance; the bound, a sum of per-term sups, is 2.3 and 2.7 times the largest value.

# %%
import numpy as np

radius = np.geomspace(1, 1e4, 200)
angle = np.linspace(0, 2 * np.pi, 721)
R, A = np.meshgrid(radius, angle)
E1, E2 = R * np.cos(A), R * np.sin(A)
inside = E2 + 270.0 > 0                          # d_m > 0
fig, ax = plt.subplots(figsize=(7, 3.8), layout="constrained")
for i, (entry, bound) in enumerate(zip(coupled, bounds)):
    f_i = sp.lambdify((S.e1, S.e2), entry.subs(numbers), "numpy")
    worst = np.where(inside, np.abs(f_i(E1, E2)), 0.0).max(axis=0)
    line, = ax.loglog(radius, worst, label=f"max |v_{i + 1}| over directions")
    ax.axhline(float(bound.subs(numbers)), ls="--", color=line.get_color(),
               label=f"bound of v_{i + 1}")
ax.set_xlabel(r"$|\tilde\xi|$ [px]")
ax.set_ylabel(r"$|\nu_{\tilde\xi,i}|$ [1/m, 1/rad] ($K$ in px$^{-2}$)")
ax.set_title("radial K: the passive output is bounded over all features")
ax.legend(fontsize=8)
show_figure(fig, alt="Log-log plot over the distance |xi~| from 1 to 10,000 px of the largest "
            "|v_1| and |v_2| over all directions, for the radial K, with each entry's bound as a "
            "dashed line: both grow, level off and stay below their bounds.")

# %% [markdown]
# ## What we found
# The identity behind (22) holds only if (19) is a function of $\tilde\xi$, and with $K$ of
# (55) it is not: its integrand has a non-zero curl, two paths to the same point give different
# $V$, and on random trajectories of the proof's own controller the supply integral falls below
# $-V(0)$ (sweep-1-37 above; 965 of 10,000 in the README's sweep). Freezing the features in $K$
# at the goal makes the form exact, and (22) then holds on the same trajectory, but
# $\nu_{\tilde\xi}$ is then unbounded; a $K$ of one weighted norm of $\tilde\xi$ is both exact
# and bounded (all four claims pass). The explicit
# (56) is not $J^T K\tilde\xi$: one term of its second entry carries $D$ where $f$ belongs, a
# factor $f/D = 4250$.

