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

v, omega, th = symbols.v, symbols.omega, symbols.th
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
plt.show()
display(verdict_table(symbolic_verdicts(["dynamics.C_skew", "dynamics.F_pd"]),
                      details=("condition", "parameter_sets")))

# %% [markdown]
# ## Step 3, (30) into (29) gives (33)
# Substituting the compensation law for $\mu_r$ and writing $\mu = \tilde\mu + \mu_{ref}$, the
# terms in $\mu_{ref}$ cancel:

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
# the paper's $l_v = 0.01$, $k_v = 0.05$. At $\tilde v = 3$ m/s the ratio is below it, so no
# constant $K_T > 0$ serves all velocity errors; one exists only on a bounded set
# $|\tilde v| \le X$, with $K_T = l_v\tanh(k_v X / l_v)/X$:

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
plt.show()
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
inequality_figure(result.t, lhs, rhs, f"(43): experiment 3, proof variant, V(0) = {V0:.3e}",
                  labels=(r"$\lambda_{min}(K_c)\,\|\nu\|^2_{2T}$",
                          r"$V(0) + \|\nu\|_{2T}\,\|\tilde\mu\|_{2T}$"),
                  ylabel="storage units [px^2]")
fig, ax = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True, layout="constrained")
ax[0].plot(result.t, result.mu[:, 0] - result.mu_ref[:, 0])
ax[0].set_ylabel(r"$\tilde v = v - v_{ref}$ [m/s]")
ax[1].plot(result.t, result.mu[:, 1] - result.mu_ref[:, 1], color="C1")
ax[1].set_ylabel(r"$\tilde\omega = \omega - \omega_{ref}$ [rad/s]")
ax[1].set_xlabel("t [s]")
plt.show()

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
