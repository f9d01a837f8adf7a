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
# The Pioneer's velocity dynamics (29) $H\dot\mu + C(\mu)\mu + F(\mu)\mu = \mu_r$ are
# compensated by (30)
# $$\mu_r = H\dot\mu_{ref} + C(\mu)\mu_{ref} + F(\mu)\mu_{ref} - T(\tilde\mu),$$
# giving the closed loop (33) and, with $V = \tfrac12\tilde\mu^T H\tilde\mu$ (34),
# $\dot V = -\tilde\mu^T F\tilde\mu - \tilde\mu^T T(\tilde\mu)$ (35). The cascade with the
# kinematic loop gives (43):
# $$\lambda_{min}(K_c)\|\nu_{\tilde\xi}\|^2_{2T} \le V(0) + \|\nu_{\tilde\xi}\|_{2T}\|\tilde\mu\|_{2T}.$$

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (dynamics, experiment, inequality_figure, paper, symbolic_verdicts,
                        symbols, trajectory_sides, verdict_table)

kv, lv, mu_t1 = symbols.kv, symbols.lv, symbols.mu_t1

# %%
H, C, F = dynamics.model_matrices()
display(Math(f"H = {sp.latex(H)},\\quad C(\\mu) = {sp.latex(C)},\\quad F(\\mu) = {sp.latex(F)}"))
display(verdict_table(symbolic_verdicts([
    "dynamics.model", "dynamics.C_skew", "dynamics.F_pd", "dynamics.closed_loop",
    "dynamics.Vdot", "dynamics.T_sector"]), details=("condition", "parameter_sets")))

# %% [markdown]
# $\tilde\mu^T T(\tilde\mu)/\|\tilde\mu\|^2$ decays to 0: a sector gain $K_T > 0$ exists only on
# a bounded set of velocity errors.

# %%
ratio = sp.lambdify(mu_t1, (paper.T_32[0] / mu_t1).subs({lv: 0.01, kv: 0.05}))
v_err = np.linspace(-1, 1, 401)
v_err = v_err[v_err != 0]
fig, ax = plt.subplots(figsize=(7, 3))
ax.plot(v_err, ratio(v_err))
ax.set_xlabel(r"velocity error $\tilde v$ [m/s]")
ax.set_ylabel(r"sector gain $\tilde v\, T_1(\tilde v) / \tilde v^2$ [1]")
plt.show()

# %% [markdown]
# ## (43) along experiment 3 with the Pioneer dynamics

# %%
result, V0, sides, _ = trajectory_sides(experiment(3), "dynamic")
lhs, rhs = sides["ineq.43"]
inequality_figure(result.t, lhs, rhs, f"(43): experiment 3, proof variant, V(0) = {V0:.3e}",
                  labels=("eps ||v_xi||^2", "V(0) + ||v_xi|| ||mu~||"),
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
# $H$, $C$ and $F$ of (29) reproduce the scalar model of the paper's reference [21]; $C$ is
# skew, $F > 0$ only on a range of speeds (both identified Pioneer sets satisfy it for
# $|v| \le 1.2$ m/s), and the saturating $T$ of (32) gives a sector gain only on bounded
# velocity errors: (30)-(40) hold under those conditions, and (43) holds along experiment 3.
