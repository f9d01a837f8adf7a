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
# With an estimated target velocity $\hat v_T$ the control law (23) no longer cancels the
# target's motion exactly. The residue, together with the velocity error of the dynamic loop,
# is the disturbance $w = \tilde\mu + J^{-1}J_T\tilde v_T$, and the paper bounds the feature
# error by it. From the passivity inequality it obtains
#
# $$\varepsilon\|\nu_{\tilde\xi}\|^2_{2T} \le \langle\nu_{\tilde\xi}, w\rangle_T + V(0) \quad (51),$$
#
# completes a square, and prints
#
# $$\|\nu_{\tilde\xi}\|^2_{2T} \le \frac{1}{\varepsilon^2}\|w\|^2_{2T} + V(0) \quad (53),\qquad
#   \|\tilde\xi\|^2_{2T} \le \frac{1}{\lambda_{min}(M)\varepsilon^2}\|w\|^2_{2T} + V(0) \quad (54),$$
#
# with $\varepsilon = \lambda_{min}(K_c)$, $M = K^T J J^T K$, and the $L_2$ gain
# $\gamma = 1/(\varepsilon\sqrt{\lambda_{min}(M)})$ (45).

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (Scenario, check_scenario, closed_loop_hinf_norm, experiment,
                        inequality_figure, paper, random_scenario, robustness,
                        symbolic_verdicts, trajectory_sides, verdict_table)

N = paper.NORMS
Nv, Nw, Pvw, V0, eps, Nxi, lam = (N[k] for k in ("Nv", "Nw", "Pvw", "V0", "eps", "Nxi", "lam"))
NAMES = {Nv: "N_v", Nw: "N_w", Pvw: "P_{vw}", V0: "V_0", eps: r"\varepsilon", Nxi: r"N_\xi",
         lam: r"\lambda_M"}


def tex(expr):
    """LaTeX of an expression in the norms, with the symbols written as in the text."""
    return sp.latex(expr, symbol_names=NAMES)

# %% [markdown]
# ## The algebra, step by step
#
# Section 4.6 works with norms on $[0, T]$. Here they are symbols:
# - $N_v = \|\nu_{\tilde\xi}\|^2_{2T} = \int_0^T \|\nu_{\tilde\xi}\|^2 dt$ and
#   $N_w = \|w\|^2_{2T}$, the squared $L_2$ norms on $[0, T]$;
# - $P_{vw} = \langle\nu_{\tilde\xi}, w\rangle_T = \int_0^T \nu_{\tilde\xi}^T w\, dt$;
# - $V_0 = V(0)$, $\varepsilon = \lambda_{min}(K_c)$;
# - $N_\xi = \|\tilde\xi\|^2_{2T}$ and $\lambda_M = \lambda_{min}(M)$.
#
# **Step 1, (51)-(52).** Add the square
# $\tfrac12\|w/\sqrt\varepsilon - \sqrt\varepsilon\,\nu_{\tilde\xi}\|^2_{2T} \ge 0$ to the right
# side of (51):

# %%
square = sp.Rational(1, 2) * (Nw / eps - 2 * Pvw + eps * Nv)
display(Math(r"\tfrac12\left\|\tfrac{w}{\sqrt\varepsilon} - \sqrt\varepsilon\,\nu\right\|^2_{2T} = "
             + tex(sp.expand(square))))
rhs52, bound = robustness.completed_square_bound()
display(Math(r"\varepsilon N_v \le P_{vw} + V_0 + \text{square} = " + tex(rhs52)
             + r"\quad (52)"))

# %% [markdown]
# **Step 2, (52) to (53).** The $P_{vw}$ terms cancel; moving $\tfrac{\varepsilon}{2}N_v$ to the
# left and dividing by $\varepsilon/2 > 0$:

# %%
display(Math(r"N_v \le " + tex(bound) + r"\quad\text{(derived)}\qquad N_v \le "
             + tex(paper.eq53_rhs) + r"\quad\text{(printed (53))}"))
region = robustness.implication_region(paper.eq53_rhs, bound, eps)
display(Math(r"\text{printed} \ge \text{derived for every trajectory} \iff \varepsilon \in "
             + tex(region)))

# %% [markdown]
# **Step 3, (53) to (54).** $\|\nu_{\tilde\xi}\|^2 = \tilde\xi^T M\tilde\xi \ge \lambda_M
# \|\tilde\xi\|^2$ at every instant, so $N_\xi \le N_v/\lambda_M$: dividing the whole bound,
# $V_0$ included:

# %%
from_53 = robustness.feature_error_bound(paper.eq53_rhs)
corrected = robustness.feature_error_bound(bound)
display(Math(r"N_\xi \le \frac{N_v}{\lambda_M} \le " + tex(from_53)
             + r"\quad\text{(from printed (53))}"))
display(Math(r"N_\xi \le " + tex(paper.eq54_rhs) + r"\quad\text{(printed (54))}"))
display(Math(r"N_\xi \le " + tex(corrected) + r"\quad\text{(corrected, from the derived bound)}"))
lam_goal = robustness.paper_lambda_M()
mantissa, exponent = f"{lam_goal:.3e}".split("e")
display(Math(r"\lambda_M \text{ with the paper's gains at the goal} = " + mantissa
             + rf"\times 10^{{{int(exponent)}}}"))

# %% [markdown]
# **Step 4, (45).** The coefficient of $N_w$ in the corrected bound is $\gamma^2$; what is left
# is a bias that (45) leaves out:

# %%
gamma_sq = sp.Poly(corrected, Nw).coeffs()[0]
display(Math(r"\gamma = " + tex(sp.sqrt(gamma_sq)) + r",\qquad N_\xi \le \gamma^2 N_w + "
             + tex(sp.expand(corrected - gamma_sq * Nw))))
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
# ### Worked: a trajectory on which printed (54) fails
# Scenario 2591 of the README's 10,000-scenario sweep (seed 3): along it $\lambda_{min}(M)$
# falls to about 4e-12, and (54), which does not divide $V(0)$ by it, is exceeded; the
# corrected form holds on the same run. (The sides are shown on a log scale.)

# %%
bad = random_scenario(Scenario(), 3, 2591)
display(verdict_table(check_scenario(bad, ["ineq.54", "ineq.54.corrected"]),
                      details=("worst_time", "certified")))
result, V0_bad, sides, lam_bad = trajectory_sides(bad, "estimated")
for claim in ("ineq.54", "ineq.54.corrected"):
    lhs, rhs = sides[claim]
    inequality_figure(result.t, lhs, rhs, f"{claim}: sweep-3-2591, V(0) = {V0_bad:.3e}",
                      labels=(r"$\|\tilde\xi\|^2_{2T}$", "the bound"),
                      ylabel=r"$\|\tilde\xi\|^2_{2T}$ [px$^2$ s]")
fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
ax.semilogy(result.t, lam_bad)
ax.set_xlabel("t [s]")
ax.set_ylabel(r"$\inf_{[0,t]}\lambda_{min}(M)$ [$\nu^2$/px$^2$] (log)")
plt.show()

# %% [markdown]
# ## Along experiment 2 with the alpha-beta estimate
# On the paper's own experiment the bounds hold: $\lambda_{min}(M)$ stays larger there.

# %%
s = experiment(2)
display(verdict_table(check_scenario(s, ["ineq.53", "ineq.53.corrected", "ineq.54.corrected"])))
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
# The ratio $\|\tilde\xi\|_{2T}/\|w\|_{2T}$ measured along the run stays far below $\gamma$, and
# the $H_\infty$ norm of the loop linearised at the goal is smaller still: $\gamma$ is a valid
# but loose bound.

# %%
q = result.extra["integrals"]
eps_value = min(s.controller.Kc)
gamma = 1 / (eps_value * np.sqrt(lam))
empirical = np.sqrt(q["xi_tilde_sq"][1:] / q["w_sq"][1:])
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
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
# not $V_0$: printed (53) needs $\varepsilon \ge 2$, which the paper's $\varepsilon = 4$ meets.
# (54) divides $N_w$ by $\lambda_M$ but not $V_0$; $\lambda_M$ is about 1.9e-9 at the goal with
# the paper's gains and smaller along some trajectories, so the printed bound is far too small:
# it fails on sweep-3-2591 above and on 44 of the 10,000 random trajectories of the README's
# sweep, while the corrected form holds on all. $\gamma$ is right with a bias term that (45)
# omits; it is 600-2000 times the linearised $H_\infty$ norm, so it says little about the
# gain the loop really has.
