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
# $$V = \int_0^{\tilde\xi} \eta^T K(\eta)\, d\eta \quad (19)$$
# with $K(\tilde\xi)$ of (55), defines $\nu_{\tilde\xi} = J^T K(\tilde\xi)\tilde\xi$ (21), and
# concludes the passivity inequality
# $$\int_0^T \nu_{\tilde\xi}^T(\mu + J^{-1}J_T v_T)\,dt \ge -V(0) \quad (22)$$
# and, with the control law (23) $\mu_{ref} = -K_c\nu_{\tilde\xi} - J^{-1}J_T v_T$, the bound
# $$\int_0^T \|\nu_{\tilde\xi}\|^2 dt \le V(0)/\lambda_{min}(K_c) \quad (26).$$

# %%
import matplotlib.pyplot as plt
import sympy as sp
from IPython.display import Math, display

from pvs_verify import (Scenario, check_scenario, experiment, inequality_figure, kinematic,
                        paper, random_scenario, symbolic_verdicts, trajectory_sides,
                        verdict_table)

# %% [markdown]
# ## The symbolic steps

# %%
display(verdict_table(symbolic_verdicts([
    "kinematic.storage", "kinematic.passivity_identity", "kinematic.v_printed",
    "kinematic.v_bounded", "kinematic.closed_loop", "kinematic.v_zero_implies_error_zero"]),
    details=("counterexample", "difference", "condition", "corrected")))

# %% [markdown]
# The integrand of (19) is not an exact form for $K$ of (55): its curl does not vanish, so $V$
# depends on the path. Freezing the features in $K$ at the goal repairs it:

# %%
curl = kinematic.storage_curl(paper.K_55)
display(Math(r"\text{curl with } K \text{ of (55)} = " + sp.latex(curl)))
display(Math(r"\text{curl with the repaired } K = "
             + sp.latex(kinematic.storage_curl(kinematic.repaired_gain_matrix()))))

# %% [markdown]
# ## (22) and (26) along experiment 2 (perfect velocity tracking, exact $v_T$)

# %%
result, V0, sides, lam = trajectory_sides(experiment(2), "kinematic")
for claim in ("ineq.22", "ineq.26"):
    lhs, rhs = sides[claim]
    labels = {"ineq.22": ("-V(0)", "supply: int v_xi^T (mu + J^-1 J_T v_T) dt"),
              "ineq.26": ("int ||v_xi||^2 dt", "V(0) / lambda_min(Kc)")}[claim]
    inequality_figure(result.t, lhs, rhs, f"{claim}: experiment 2, proof variant, V(0) = {V0:.3e}",
                      labels=labels, ylabel="storage units [px^2]")
plt.show()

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
    inequality_figure(result.t, lhs, rhs, f"(22), sweep-1-37, {variant}",
                      labels=("-V(0)", "supply: int v_xi^T (mu + J^-1 J_T v_T) dt"),
                      ylabel="storage units [px^2]")
plt.show()
