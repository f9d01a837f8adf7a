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
# # 1. The vision model (Section 3)
#
# The paper models the camera on the robot by two image features of a cylinder of diameter $D$:
# the image x-coordinate of its centre and its apparent width,
#
# $$\xi = \begin{bmatrix} x_m \\ d_m \end{bmatrix} = \begin{bmatrix} f \tan\varphi \\ \dfrac{f D}{d\cos\varphi} \end{bmatrix} \quad (6)$$
#
# and by the model $\dot\xi = J\mu + J_T v_T$ (14). Every matrix below is **derived** by
# `derivations.vision` from the pinhole projection and the unicycle kinematics, then compared
# with the formula the paper prints (`derivations.paper`).

# %%
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, Math, display

from pvs_verify import paper, symbolic_verdicts, verdict_table, vision

# %% [markdown]
# ## Features, $J_1$, $J_2$, $A$, $J_0$: derived and printed

# %%
pairs = [("xi (6)", vision.features_from_projection(), paper.features_6),
         ("J1 (8)", vision.image_jacobian_polar(), paper.J1_8),
         ("J2 (9)", vision.robot_polar_jacobian(), paper.J2_9),
         ("A (10)", vision.target_velocity_map(), paper.A_10),
         ("J0 (11)", vision.target_polar_jacobian(), paper.J0_11),
         ("J_T (15)", vision.target_jacobian(), paper.JT_15),
         ("J (16)", vision.image_jacobian(), paper.J_16)]
for name, derived, printed in pairs:
    display(Markdown(f"**{name}**, derived (left) and as printed (right):"))
    display(Math(sp.latex(derived) + r"\qquad" + sp.latex(printed)))

# %% [markdown]
# ## Verdicts
# The direct check of (14) differentiates the features of a moving target seen from a moving
# robot in world coordinates and compares with $J\mu + J_T v_T$.

# %%
display(verdict_table(symbolic_verdicts([
    "vision.features", "vision.J1", "vision.J2", "vision.A", "vision.J0", "vision.JT", "vision.J",
    "vision.model", "vision.J_invertible", "vision.Jinv_JT"])))

# %% [markdown]
# $J$ is never singular for a target in view, and the feed-forward of (23) is simple:

# %%
display(Math(r"\det J = " + sp.latex(sp.factor(vision.image_jacobian().det()))))
display(Math(r"J^{-1} J_T = " + sp.latex(vision.feedforward_matrix())))

# %% [markdown]
# ## What a camera really sees of a cylinder
# The paper's $d_m$ projects two end points of a diameter parallel to the image plane. A real
# cylinder shows its two tangent lines; the relative error of $d_m$ against that silhouette:

# %%
sil = vision.silhouette_features()
model = vision.features_from_projection().subs(vision.d, vision.D / (2 * vision.rho))
ratio = sp.lambdify((vision.rho, vision.phi), sp.simplify(sil[1] / model[1]))
d = np.linspace(0.4, 3.0, 200)
fig, ax = plt.subplots(figsize=(7, 3.5))
for bearing in (0.0, 0.15, 0.3):
    ax.plot(d, 100 * (ratio(0.1 / d, bearing) - 1), label=rf"$\varphi$ = {bearing} rad")
ax.set_xlabel("distance d [m] (D = 0.2 m)")
ax.set_ylabel(r"width error: silhouette / $d_m$ - 1 [%]")
ax.legend()
plt.show()

# %% [markdown]
# ## What we found
# Every matrix of Section 3 derived from the geometry equals the printed one: $J_1$, $J_2$,
# $A$, $J_0$, $J_T$, $J$ and the model (14). $J$ is never singular for a target in view, so the
# feed-forward $J^{-1}J_T$ of (23) exists. The features (6) are those of two end points of a
# diameter; a real cylinder's silhouette gives a width that differs by the percentages plotted,
# vanishing only for a far target straight ahead.
