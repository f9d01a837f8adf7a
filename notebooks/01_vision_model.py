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
from IPython.display import Math, display

from pvs_verify import paper, symbolic_verdicts, verdict_table, vision

# %% [markdown]
# ## The derivation, step by step
# Each step below is computed by `pv.vision` from the previous one; the paper's printed form
# (`pv.paper`) is shown beside it, and the verdict of the comparison after it.
#
# **Step 1, (3)-(4).** A pinhole camera of focal length $f$ maps a point $(x, z)$ of the camera
# frame to the image coordinate $f x / z$. The centre of the target gives $x_m$; the two end
# points of the diameter, parallel to the image plane at the centre's depth, give the width $d_m$:

# %%
display(Math(r"\xi(x_{Tmc}, z_{Tmc}) = " + sp.latex(vision.features_in_camera())))

# %% [markdown]
# **Step 2, (5)-(6).** In the relative posture, the centre is at $x_{Tmc} = d\sin\varphi$,
# $z_{Tmc} = d\cos\varphi$:

# %%
def compare_step(claim, derived, printed, name):
    display(Math(name + r"_{derived} = " + sp.latex(derived) + r"\qquad " + name
                 + r"_{printed} = " + sp.latex(printed)))
    display(verdict_table(symbolic_verdicts([claim])))


compare_step("vision.features", vision.features_from_projection(), paper.features_6, r"\xi")

# %% [markdown]
# **Step 3, (7)-(8).** $J_1 = \partial(\xi_1, \xi_2)/\partial(\varphi, d)$:

# %%
compare_step("vision.J1", vision.image_jacobian_polar(), paper.J1_8, "J_1")

# %% [markdown]
# **Step 4, (9).** With the target fixed, the unicycle (1) moves $(\varphi, d)$ at
# $[\dot\varphi, \dot d]^T = J_2 [v, \omega]^T$; $J_2$ comes from differentiating
# $\varphi = \operatorname{atan2}(x_{Tmc}, z_{Tmc})$ and $d = |(x_{Tmc}, z_{Tmc})|$ along (1):

# %%
compare_step("vision.J2", vision.robot_polar_jacobian(), paper.J2_9, "J_2")

# %% [markdown]
# **Step 5, (10)-(11).** With the robot fixed, the target's velocity in the camera frame is
# $v_T = A[\dot\varphi, \dot d]^T$, and $J_0 = A^{-1}$:

# %%
compare_step("vision.A", vision.target_velocity_map(), paper.A_10, "A")
compare_step("vision.J0", vision.target_polar_jacobian(), paper.J0_11, "J_0")

# %% [markdown]
# **Step 6, (12)-(16).** In the image features, $J = J_1 J_2$ and $J_T = J_1 J_0$, and
# $\dot\xi = J\mu + J_T v_T$ (14):

# %%
compare_step("vision.J", vision.image_jacobian(), paper.J_16, "J")
compare_step("vision.JT", vision.target_jacobian(), paper.JT_15, "J_T")

# %% [markdown]
# ## All the verdicts of Section 3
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
