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
