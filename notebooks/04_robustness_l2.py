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
# # 4. Robustness and the $L_2$ gain (Section 4.6)
#
# With the estimated target velocity, $w = \tilde\mu + J^{-1}J_T\tilde v_T$ and the paper
# completes a square in (51) to reach
# $$\|\nu_{\tilde\xi}\|^2_{2T} \le \frac{1}{\varepsilon^2}\|w\|^2_{2T} + V(0) \quad (53),\qquad
#   \|\tilde\xi\|^2_{2T} \le \frac{1}{\lambda_{min}(M)\varepsilon^2}\|w\|^2_{2T} + V(0) \quad (54),$$
# with $M = K^T J J^T K$ and $\gamma = 1/(\varepsilon\sqrt{\lambda_{min}(M)})$.

# %%
import matplotlib.pyplot as plt
import numpy as np

import sympy as sp
from IPython.display import Markdown, Math, display

from pvs_verify import (closed_loop_hinf_norm, experiment, inequality_figure, robustness,
                        symbolic_verdicts, trajectory_sides, verdict_table)

# %% [markdown]
# ## The algebra, step by step
#
# Section 4.6 works with norms on $[0, T]$; here they are symbols:
# $N_v = \|\nu_{\tilde\xi}\|^2_{2T}$, $N_w = \|w\|^2_{2T}$,
# $P_{vw} = \langle\nu_{\tilde\xi}, w\rangle_T$, $V_0 = V(0)$,
# $\varepsilon = \lambda_{min}(K_c)$, $N_\xi = \|\tilde\xi\|^2_{2T}$ and
# $\lambda_M = \lambda_{min}(M)$ with $M = K^T J J^T K$.

# %%
rhs52, bound = robustness.completed_square_bound()
display(Math(r"\varepsilon N_v \le " + sp.latex(rhs52) + r"\quad\text{((51) with the square completed)}"))
display(Math(r"N_v \le " + sp.latex(bound) + r"\quad\text{(solved for } N_v)"))
display(verdict_table(symbolic_verdicts(["robustness.eq53", "robustness.eq54",
                                         "robustness.gamma"]),
                      details=("corrected", "condition", "paper", "bias")))

# %% [markdown]
# ### Worked: where printed (53) follows from the derivation
# The derivation gives $N_v \le N_w/\varepsilon^2 + 2V_0/\varepsilon$; the paper prints
# $N_v \le N_w/\varepsilon^2 + V_0$. The printed bound follows from the derived one iff
# $2V_0/\varepsilon \le V_0$, i.e. $\varepsilon \ge 2$ (the paper's $\varepsilon = 4$ is inside):

# %%
eps_values = np.linspace(0.5, 6, 200)
fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
ax.plot(eps_values, 2 / eps_values, label="derived: 2 V(0) / eps")
ax.plot(eps_values, np.ones_like(eps_values), "--", label="printed (53): V(0)")
ax.axvline(2, color="0.5", lw=0.8)
ax.axvline(4, color="C2", lw=0.8, ls=":")
ax.set_xlabel(r"$\varepsilon = \lambda_{min}(K_c)$ [1/s]")
ax.set_ylabel("V(0) term of the bound [in units of V(0)]")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## Along experiment 2 with the alpha-beta estimate

# %%
s = experiment(2)
result, V0, sides, lam = trajectory_sides(s, "estimated")
for claim in ("ineq.53", "ineq.53.corrected", "ineq.54.corrected"):
    lhs, rhs = sides[claim]
    inequality_figure(result.t, lhs, rhs, claim,
                      labels=("left side", "right side (the bound)"),
                      ylabel=("||xi~||^2_2T [px^2 s]" if claim.startswith("ineq.54")
                              else "||v_xi||^2_2T [px^2 s]"))
plt.show()

# %% [markdown]
# ## Empirical gain, $\gamma$, and the linearised $H_\infty$ norm

# %%
q = result.extra["integrals"]
eps = min(s.controller.Kc)
gamma = 1 / (eps * np.sqrt(lam))
empirical = np.sqrt(q["xi_tilde_sq"][1:] / q["w_sq"][1:])
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.semilogy(result.t[1:], empirical, label="||xi~||_2T / ||w||_2T")
ax.semilogy(result.t, gamma, "--", label="gamma(T) = 1/(eps sqrt(inf lambda_min M))")
ax.axhline(closed_loop_hinf_norm(s), color="k", lw=0.8, label="H-inf norm, linearised")
ax.set_xlabel("T [s]")
ax.set_ylabel(r"L2 gain $\|\tilde\xi\|_{2T} / \|w\|_{2T}$ [px / (m/s)] (log)")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## What we found
# (52) is (51) with the square completed, but solving it for $N_v$ gives $2V_0/\varepsilon$,
# not $V_0$: printed (53) needs $\varepsilon \ge 2$. (54) divides $N_w$ by $\lambda_M$ but not
# $V_0$; with $\lambda_M$ as small as 1e-9 the printed bound is far too small, and it fails on
# 44 of 10,000 random trajectories while the corrected form holds on all. $\gamma$ is right
# with a bias term that (45) omits; it is 600-2000 times the linearised $H_\infty$ norm.

