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

from pvs_verify import (closed_loop_hinf_norm, experiment, inequality_figure, robustness,
                        symbolic_verdicts, trajectory_sides)

# %% [markdown]
# ## The algebra, step by step

# %%
rhs52, bound = robustness.completed_square_bound()
print("(51) + completed square:", rhs52)
print("solved for ||v||^2:     ", bound)
for v in symbolic_verdicts(["robustness.eq53", "robustness.eq54", "robustness.gamma"]):
    print(f"\n{v.id} [{v.status}] {v.summary}")
    for key in ("derived", "printed", "corrected", "condition", "paper", "bias"):
        if key in v.detail:
            print(f"    {key}: {v.detail[key]}")

# %% [markdown]
# ## Along experiment 2 with the alpha-beta estimate

# %%
s = experiment(2)
result, V0, sides, lam = trajectory_sides(s, "estimated")
for claim in ("ineq.53", "ineq.53.corrected", "ineq.54.corrected"):
    lhs, rhs = sides[claim]
    inequality_figure(result.t, lhs, rhs, claim)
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
ax.legend(fontsize=8)
plt.show()
