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
# with $\varepsilon = \lambda_{min}(K_c)$ and $M = K^T J J^T K$. The $L_2$-gain inequality the
# paper aims at is (45), $\int_0^T\|\tilde\xi\|^2dt < \gamma^2\int_0^T\|w\|^2dt$, with
# $\gamma = 1/(\varepsilon\sqrt{\lambda_{min}(M)})$ defined after (54).

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (Scenario, check_scenario, closed_loop_hinf_norm, experiment,
                        inequality_figure, paper, random_scenario, robustness,
                        symbolic_verdicts, trajectory_sides, verdict_table)
from pvs_verify import show_figure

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
# **Their units.** With the units of notebook 2 ($\tilde\xi$ in px, $K$ in px$^{-4}$ for pure
# numbers $k_i$, $V$ in px$^{-2}$), and for the $\omega$ entries (rad taken as 1):
# $N_v$ is in px$^{-4}$ s. $w = \tilde\mu + J^{-1}J_T\tilde v_T$ is a velocity, so $N_w$ is in
# s$^{-1}$. $P_{vw}$ and $V_0$ are in px$^{-2}$, $\varepsilon$ in px$^2$/s, $N_\xi$ in
# px$^2$ s, $\lambda_M$ in px$^{-6}$, and $\gamma$ in px s.
# (51) and (52) are consistent: every term is px$^{-2}$. The derived bound
# $N_v \le N_w/\varepsilon^2 + 2V_0/\varepsilon$ is consistent, every term px$^{-4}$ s. The
# printed (53) adds $V_0$, in px$^{-2}$, to terms in px$^{-4}$ s. The printed (54) adds $V_0$ to
# terms in px$^2$ s. Whatever the unit $\kappa$ of $K$: (53) would need $\kappa = $ 1/(px$^2$ s)
# and (54) $\kappa$ = s, so no choice makes both consistent. The corrected forms are consistent
# in every choice.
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
# \|\tilde\xi\|^2$ at every instant, with $\lambda_M$ the infimum of $\lambda_{min}(M(t))$ over
# $[0, T]$ ($M$ varies along the trajectory). So $N_\xi \le N_v/\lambda_M$, dividing the whole
# bound, $V_0$ included:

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
# **Step 4, $\gamma$ (defined after (54)) against (45).** The coefficient of $N_w$ in the
# corrected bound is $\gamma^2$. What is left is a bias that the gain inequality (45) leaves out:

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
# $N_v \le N_w/\varepsilon^2 + V_0$. As numbers, the printed bound follows from the derived
# one iff $2V_0/\varepsilon \le V_0$, i.e. $\varepsilon \ge 2$. The paper's
# $\varepsilon = 4$ (in px$^2$/s) is inside. Since $V_0$ and $2V_0/\varepsilon$ differ in
# units, this compares $\varepsilon$ with a pure number. The condition holds in the paper's
# units (px, m, s) and may fail in others (the same $K_c$ is 0.004 px$^2$/ms):

# %%
eps_values = np.linspace(0.5, 6, 200)
fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
ax.plot(eps_values, 2 / eps_values, label="derived: 2 V(0) / eps")
ax.plot(eps_values, np.ones_like(eps_values), "--", label="printed (53): V(0)")
ax.axvline(2, color="0.5", lw=0.8)
ax.axvline(4, color="C2", lw=0.8, ls=":")
ax.set_xlabel(r"$\varepsilon = \lambda_{min}(K_c)$ [px$^2$/s]")
ax.set_ylabel("V(0) term / V(0) [SI numbers]")
ax.legend(fontsize=8)
show_figure(fig, alt="The V(0) term of the bound on ||v_xi||^2_2T divided by V(0), over eps "
            "from 0.5 to 6: the derived 2/eps falls below the printed 1 at eps = 2 (grey line); "
            "the paper's eps = 4 is marked.")

# %% [markdown]
# ### Worked: a trajectory on which printed (54) fails
# Scenario 2591 of the README's 10,000-scenario sweep (seed 3): along it $\lambda_{min}(M)$
# falls to about 4e-12, and (54), which does not divide $V(0)$ by it, is exceeded; the
# corrected form holds on the same run. Each figure's axis says when it uses a log scale
# (sides that span more than three decades).

# %%
bad = random_scenario(Scenario(), 3, 2591)
display(verdict_table(check_scenario(bad, ["ineq.54", "ineq.54.corrected"]),
                      details=("worst_time", "certified")))
result, V0_bad, sides, lam_bad = trajectory_sides(bad, "estimated")
for claim in ("ineq.54", "ineq.54.corrected"):
    lhs, rhs = sides[claim]
    fig = inequality_figure(result.t, lhs, rhs,
                            f"{claim}: sweep-3-2591, V(0) = {V0_bad:.3e} px$^{{-2}}$",
                            labels=(r"$\|\tilde\xi\|^2_{2T}$", "the bound"),
                            ylabel=r"$\|\tilde\xi\|^2_{2T}$ and the bound [px$^2$ s]")
    show_figure(fig, alt=f"Both sides of {claim[5:]} over T along sweep-3-2591: "
                + ("the left side rises above the printed bound." if claim == "ineq.54"
                   else "the left side stays below the corrected bound."))
fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
ax.semilogy(result.t, lam_bad)
ax.set_xlabel("t [s]")
ax.set_ylabel(r"$\inf_{[0,t]}\lambda_{min}(M)$ [px$^{-6}$] (log scale)")
show_figure(fig, alt=f"The infimum over [0, t] of lambda_min(M) along sweep-3-2591, on a log "
            f"scale: from {lam_bad[0]:.2g} px^-6 at t = 0 to {lam_bad.min():.2g} px^-6.")

# %% [markdown]
# ## Along experiment 2 with the alpha-beta estimate
# On the paper's own experiment the bounds hold: $\lambda_{min}(M)$ stays larger there.

# %%
s = experiment(2)
display(verdict_table(check_scenario(s, ["ineq.53", "ineq.53.corrected", "ineq.54.corrected"])))
result, V0, sides, lam = trajectory_sides(s, "estimated")
for claim in ("ineq.53", "ineq.53.corrected", "ineq.54.corrected"):
    lhs, rhs = sides[claim]
    fig = inequality_figure(
        result.t, lhs, rhs, claim, labels=("left side", "right side (the bound)"),
        ylabel=(r"$\|\tilde\xi\|^2_{2T}$ [px$^2$ s]" if claim.startswith("ineq.54") else
                r"$\|\nu\|^2_{2T}$ [px$^{-4}$ s]" + ("" if "corrected" in claim
                                                      else "; V(0) added in px$^{-2}$")))
    show_figure(fig, alt=f"Both sides of {claim[5:]} over T along experiment 2 with the "
                "alpha-beta estimate: the left side stays below the bound.")

# %% [markdown]
# ## One run's ratio, $\gamma$, and the linearised $H_\infty$ norm
# The $L_2$ gain of the map $w \to \tilde\xi$ is a supremum over all disturbances $w$ of a
# loop that starts at the goal. The ratio $\|\tilde\xi\|_{2T}/\|w\|_{2T}$ along this run is not
# that gain. The run starts away from the goal, so $\tilde\xi$ is mostly the response to
# $\tilde\xi(0)$, the bias of (54), not to $w$. What the corrected (54) bounds is
# $\|\tilde\xi\|^2_{2T} \le \gamma^2\|w\|^2_{2T} + 2V(0)/(\varepsilon\lambda_M)$, so the
# ratio is below $\sqrt{\gamma^2 + 2V(0)/(\varepsilon\lambda_M\|w\|^2_{2T})}$. Here $w$ dies out
# within the first second: the velocity error of the dynamics vanishes and the estimate
# converges (the growth of $\|w\|^2_{2T}$ after 1 s is printed below). But the proof's controller does not
# reach the goal, and the error left at the end is printed below. So $\|\tilde\xi\|_{2T}$ grows
# like $\sqrt T$ and the ratio with it. The ratio shows that this run's error does not come from
# $w$, and that the bound holds on it. It says nothing about the gain. The $H_\infty$ norm of the
# loop linearised at the goal is the gain for small disturbances near the goal, a lower bound
# for any valid $\gamma$.

# %%
q = result.extra["integrals"]
eps_value = min(s.controller.Kc)
gamma = 1 / (eps_value * np.sqrt(lam))
ratio = np.sqrt(q["xi_tilde_sq"][1:] / q["w_sq"][1:])
bound = np.sqrt(gamma[1:] ** 2 + 2 * V0 / (eps_value * lam[1:]) / q["w_sq"][1:])
hinf = closed_loop_hinf_norm(s)
final = result.signals["xi_tilde"][-1]
one_second = int(np.searchsorted(result.t, 1.0))
display(Math(rf"\tilde\xi(T_{{end}}) = ({final[0]:.1f}, {final[1]:.1f})\ \mathrm{{px}},\quad "
             rf"\|w\|^2_{{2T}}: {q['w_sq'][one_second]:.3g}\ \text{{at 1 s}},\ {q['w_sq'][-1]:.3g}"
             rf"\ \text{{at the end}}\ [\mathrm{{s^{{-1}}}}];\quad \gamma / \|G\|_\infty \in "
             rf"[{gamma.min() / hinf:.0f}, {gamma.max() / hinf:.0f}]"))
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
ax.semilogy(result.t[1:], ratio, label=r"this run's ratio $\|\tilde\xi\|_{2T}/\|w\|_{2T}$")
ax.semilogy(result.t[1:], bound, ":", label="its bound from corrected (54)")
ax.semilogy(result.t, gamma, "--", label=r"$\gamma(T) = 1/(\varepsilon\sqrt{\inf\lambda_{min}M})$")
ax.axhline(hinf, color="k", lw=0.8, label=r"$H_\infty$ norm, linearised at the goal")
ax.set_xlabel("T [s]")
ax.set_ylabel("ratio, bound and gains [px s] (log scale)")
ax.legend(fontsize=8)
show_figure(fig, alt="On a log scale over T: the ratio ||xi~||_2T / ||w||_2T along experiment 2, "
            "growing with T; its bound from the corrected (54), above it; gamma(T), above the "
            "ratio and growing as the infimum of lambda_min(M) falls; and the linearised H-infinity "
            "norm, a constant below both.")

# %% [markdown]
# ## The linearised loop in frequency
# Near the goal the loop is linear, $\dot{\tilde\xi} = A\tilde\xi + Bw$ (Section 4.6 with the
# controller's $K$ and $K_c$ at $\tilde\xi = 0$). As a python-control `StateSpace` it gives its
# poles, and the singular values of $G(j\omega) = (j\omega I - A)^{-1}B$ over frequency: the
# gain from a disturbance $w$ of frequency $\omega$ to $\tilde\xi$, in the best and the worst
# direction. The $H_\infty$ norm is the supremum of the largest one over $\omega$ (printed below
# beside the largest on the grid and the static gain $G(0) = -A^{-1}B$); the bound
# $\gamma$ of (45) holds for every disturbance, so it lies above the whole curve.

# %%
import control

from pvs_verify import feature_loop, state_space

G = state_space(*feature_loop(s))
poles = G.poles()
omega = np.logspace(-4, 2, 400)
sigma = np.asarray(control.singular_values_response(G, omega).magnitude)[:, 0, :]
dc = np.linalg.svd(np.atleast_2d(G.dcgain()), compute_uv=False)[0]
display(Math(r"\text{poles: } " + ",\\ ".join(f"{p.real:.3f}" + (f"{p.imag:+.3f}j" if p.imag else "")
                                             for p in poles)
             + rf"\ \mathrm{{rad/s}};\quad \max_\omega \sigma_{{max}} = {sigma[0].max():.4g},\ "
             rf"\sigma_{{max}}(G(0)) = {dc:.4g},\ \|G\|_\infty = {hinf:.4g}\ \text{{px s}}"))
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
ax.loglog(omega, sigma[0], label=r"$\sigma_{max}(G(j\omega))$")
ax.loglog(omega, sigma[1], label=r"$\sigma_{min}(G(j\omega))$")
ax.axhline(hinf, color="k", lw=0.8, label=r"$\|G\|_\infty$")
ax.axhline(gamma.min(), ls="--", color="C3", label=r"smallest $\gamma(T)$ along the run")
for p in poles:
    ax.axvline(abs(p), ls=":", color="0.5", lw=0.8)
ax.set_xlabel(r"$\omega$ [rad/s] (dotted: the poles' magnitudes)")
ax.set_ylabel(r"gain $w \to \tilde\xi$ [px s]")
ax.legend(fontsize=8)
show_figure(fig, alt="On log-log axes over frequency: the largest and smallest singular values "
            "of the loop linearised at the goal, flat at low frequency and falling beyond the "
            "poles' magnitudes; the H-infinity norm as a line touching the largest; the "
            "smallest gamma along the run, a dashed line far above both.")

# %% [markdown]
# ## What we found
# (52) is (51) with the square completed, but solving it for $N_v$ gives $2V_0/\varepsilon$,
# not $V_0$: printed (53) needs $\varepsilon \ge 2$, which the paper's $\varepsilon = 4$ meets
# in its units (a condition that depends on the units, since the two terms differ in them).
# (54) divides $N_w$ by $\lambda_M$ but not $V_0$; $\lambda_M$ is about 1.9e-9 at the goal with
# the paper's gains and smaller along some trajectories, so the printed bound is far too small:
# it fails on sweep-3-2591 above and on 44 of the 10,000 random trajectories of the README's
# sweep, while the corrected form holds on all. $\gamma$ is right with a bias term that (45)
# omits. Along experiment 2 it is several hundred to a few thousand times the linearised
# $H_\infty$ norm (the ratio is printed above), so it says little about the gain the loop has
# near the goal. The ratio of one run is no gain: it grows with $T$ because the proof's
# controller leaves an error that $w$ did not cause. The printed (53) and (54) also add $V(0)$
# to terms in other units; the corrected forms do not.
