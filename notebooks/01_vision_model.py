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
from matplotlib.patches import Arc, Circle, Rectangle

from pvs_verify import experiment, paper, symbolic_verdicts, symbols, verdict_table, vision
from pvs_verify import show_figure
from pvs_verify import ROBOT_RADIUS
from pvs_verify import guide_markdown

# %% [markdown]
# ## How to read a verdict

# %%
display(Markdown(guide_markdown()))

# %% [markdown]
# ## The geometry (the paper's Figs. 1-3)
# The robot is a unicycle (1) whose point $C$, mid-axle, carries the camera. The camera frame
# has $Z_{mc}$ along the heading and $X_{mc}$ to the robot's right. The target is a cylinder of
# diameter $D$ at distance $d$ from $C$ and bearing $\varphi$ from the optical axis (positive
# to the right), (5). It is seen as the image x-coordinate $x_m$ of its centre and the
# apparent width $d_m$, (3)-(4). Below, everything is computed by `pv.vision` at the start
# of experiment 1 (`pv.experiment(1)`): the frames by `world_to_camera`/`camera_to_world`,
# $(\varphi, d)$ by `polar_posture`, and $(x_m, d_m)$ by `features_in_camera`, (4). They are
# checked against (6), $\xi(\varphi, d)$.

# %%
s = experiment(1)
(rx, ry, heading), (tx, ty) = s.robot.pose, s.target.position
f_px, D_m, width = s.camera.f, s.camera.D, s.camera.image_width
camera_of = sp.lambdify((vision.X, vision.Y, vision.theta),
                        vision.world_to_camera(vision.X, vision.Y, vision.theta))
world_of = sp.lambdify((vision.xc, vision.zc, vision.theta),
                       vision.camera_to_world(vision.xc, vision.zc, vision.theta))
posture = sp.lambdify((vision.X, vision.Y, vision.theta),
                      vision.polar_posture(vision.X, vision.Y, vision.theta))
features = sp.lambdify((vision.xc, vision.zc, symbols.f, symbols.D), vision.features_in_camera())
from_polar = sp.lambdify((symbols.phi, symbols.d, symbols.f, symbols.D),
                         vision.features_from_projection())
x_tmc, z_tmc = camera_of(tx - rx, ty - ry, heading)
bearing, distance = posture(tx - rx, ty - ry, heading)
x_m, d_m = np.ravel(features(x_tmc, z_tmc, f_px, D_m))
assert np.allclose(np.ravel(from_polar(bearing, distance, f_px, D_m)), (x_m, d_m))   # (6)
display(Math(rf"x_{{Tmc}} = {x_tmc:.3f}\ \mathrm{{m}},\ z_{{Tmc}} = {z_tmc:.3f}\ \mathrm{{m}};"
             rf"\quad d = {distance:.3f}\ \mathrm{{m}},\ \varphi = {np.degrees(bearing):.1f}^\circ;"
             rf"\quad x_m = {x_m:.1f}\ \mathrm{{px}},\ d_m = {d_m:.1f}\ \mathrm{{px}}"))

# %%
def draw_geometry():
    fig, (top, image) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained",
                                     gridspec_kw={"width_ratios": [1.5, 1]})
    C = np.array([rx, ry])
    to_world = lambda xc, zc: C + np.ravel(world_of(xc, zc, heading))
    # the robot: body, wheels across the axle, heading
    top.add_patch(Circle(C, ROBOT_RADIUS, fc="0.92", ec="0.3"))
    for side in (-1, 1):
        wheel = to_world(side * 0.8 * ROBOT_RADIUS, 0.0)
        top.add_patch(Rectangle(wheel - (0.08, 0.025), 0.16, 0.05, angle=np.degrees(heading),
                                rotation_point="center", fc="0.2"))
    top.plot(*C, "ko", ms=4)
    top.annotate("C", C, xytext=(-14, -14), textcoords="offset points")
    # the camera frame at C
    for (xc, zc), name in (((0.45, 0.0), r"$X_{mc}$"), ((0.0, 0.45), r"$Z_{mc}$")):
        tip = to_world(xc, zc)
        top.annotate("", tip, C, arrowprops=dict(arrowstyle="->", color="C0", lw=1.5))
        top.annotate(name, tip, xytext=(4, 4), textcoords="offset points", color="C0")
    # the target, the diameter P1 P2 parallel to the image plane, d and phi
    T = np.array([tx, ty])
    top.add_patch(Circle(T, D_m / 2, fc="C3", alpha=0.35, ec="C3"))
    P1, P2 = to_world(x_tmc - D_m / 2, z_tmc), to_world(x_tmc + D_m / 2, z_tmc)
    top.plot(*np.transpose([P1, P2]), "C3-", lw=2)
    top.annotate(r"$P_1$", P1, xytext=(-6, 8), textcoords="offset points", color="C3")
    top.annotate(r"$P_2$", P2, xytext=(-6, -16), textcoords="offset points", color="C3")
    top.plot(*np.transpose([C, T]), "k--", lw=1)
    top.annotate(rf"$d$ = {distance:.2f} m", (C + T) / 2, xytext=(0, 8),
                 textcoords="offset points", ha="center")
    axis_deg, target_deg = np.degrees(heading), np.degrees(np.arctan2(*(T - C)[::-1]))
    top.add_patch(Arc(C, 1.2, 1.2, theta1=min(axis_deg, target_deg),
                      theta2=max(axis_deg, target_deg), color="C2", lw=1.5))
    mid = np.radians((axis_deg + target_deg) / 2)
    top.annotate(rf"$\varphi$ = {np.degrees(bearing):.1f}°", C + 0.62 * np.array([np.cos(mid), np.sin(mid)]),
                 xytext=(6, 0), textcoords="offset points", color="C2", va="center")
    top.set_aspect("equal")
    top.set_xlim(rx - 0.5, tx + 0.4)
    top.set_ylim(ry - 0.55, ty + 0.45)
    top.set_xlabel("world x [m]")
    top.set_ylabel("world y [m]")
    top.set_title("top view: robot, camera frame, target (Figs. 1, 3)", fontsize=9)
    # the image row: the target's image between x_m - d_m/2 and x_m + d_m/2 (Fig. 2)
    image.add_patch(Rectangle((-width / 2, 0), width, 1, fc="none", ec="0.3"))
    image.add_patch(Rectangle((x_m - d_m / 2, 0.25), d_m, 0.5, fc="C3", alpha=0.35, ec="C3"))
    image.axvline(0, color="0.6", lw=0.8)
    image.annotate("", (x_m, 0.15), (0, 0.15), arrowprops=dict(arrowstyle="->", color="C0"))
    image.annotate(rf"$x_m$ = {x_m:.0f} px", (x_m / 2, 0.08), ha="center", color="C0")
    image.annotate("", (x_m - d_m / 2, 0.85), (x_m + d_m / 2, 0.85),
                   arrowprops=dict(arrowstyle="<->", color="C3"))
    image.annotate(rf"$d_m$ = {d_m:.0f} px", (x_m, 0.9), ha="center", color="C3")
    image.set_xlim(-width / 2 - 20, width / 2 + 20)
    image.set_ylim(-0.05, 1.05)
    image.set_yticks([])
    image.set_xlabel("image x-coordinate [px] (0: optical axis; left < 0)")
    image.set_ylabel("image row (height not modelled)")
    image.set_title(rf"the image, {width:.0f} px wide, $f$ = {f_px:.0f} px (Fig. 2)", fontsize=9)
    return fig


show_figure(draw_geometry(), alt=(
    f"Geometry at the start of experiment 1, robot pose x = {rx:.2f} m, y = {ry:.2f} m, heading "
    f"{np.degrees(heading):.1f}°; target cylinder of diameter D = {D_m:.2f} m centred at "
    f"({tx:.2f}, {ty:.2f}) m. Left, a top view: the robot at C with its wheels, the camera "
    f"frame (Z_mc along the heading, X_mc to the right), the target, the diameter P1 P2 "
    f"parallel to the image plane, the distance d = {distance:.2f} m from C to the target's "
    f"centre and the bearing φ = {np.degrees(bearing):.1f}° from Z_mc (negative: the target is "
    f"to the left). Right, the image row {width:.0f} px wide: the target's image centred at "
    f"x_m = {x_m:.0f} px (left of the optical axis) with width d_m = {d_m:.0f} px."))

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
def compare_step(claim, derived, printed, name, number):
    display(Math(r"\text{derived: } " + name + " = " + sp.latex(derived) + r"\qquad"
                 + rf"\text{{printed {number}: }} " + name + " = " + sp.latex(printed)))
    display(verdict_table(symbolic_verdicts([claim])))


compare_step("vision.features", vision.features_from_projection(), paper.features_6, r"\xi", "(6)")

# %% [markdown]
# **Step 3, (7)-(8).** $J_1 = \partial(\xi_1, \xi_2)/\partial(\varphi, d)$:

# %%
compare_step("vision.J1", vision.image_jacobian_polar(), paper.J1_8, "J_1", "(8)")

# %% [markdown]
# **Step 4, (9).** With the target fixed, the unicycle (1) moves $(\varphi, d)$ at
# $[\dot\varphi, \dot d]^T = J_2 [v, \omega]^T$; $J_2$ comes from differentiating
# $\varphi = \operatorname{atan2}(x_{Tmc}, z_{Tmc})$ and $d = |(x_{Tmc}, z_{Tmc})|$ along (1):

# %%
compare_step("vision.J2", vision.robot_polar_jacobian(), paper.J2_9, "J_2", "(9)")

# %% [markdown]
# **Step 5, (10)-(11).** With the robot fixed, the target's velocity in the camera frame is
# $v_T = A[\dot\varphi, \dot d]^T$, and $J_0 = A^{-1}$:

# %%
compare_step("vision.A", vision.target_velocity_map(), paper.A_10, "A", "(10)")
compare_step("vision.J0", vision.target_polar_jacobian(), paper.J0_11, "J_0", "(11)")

# %% [markdown]
# **Step 6, (12)-(16).** In the image features, $J = J_1 J_2$ and $J_T = J_1 J_0$, and
# $\dot\xi = J\mu + J_T v_T$ (14):

# %%
compare_step("vision.J", vision.image_jacobian(), paper.J_16, "J", "(16)")
compare_step("vision.JT", vision.target_jacobian(), paper.JT_15, "J_T", "(15)")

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
show_figure(fig, alt="The relative error of the paper's width d_m against the width of a real "
            "cylinder's silhouette, in percent, over the distance d from 0.4 to 3 m (D = 0.2 m), "
            "for bearings 0, 0.15 and 0.3 rad: it falls with the distance towards sec(φ) - 1 "
            "(about 0, 1.1 and 4.7 %), so it vanishes only for a far target straight ahead.")

# %% [markdown]
# ## What we found
# Every matrix of Section 3 derived from the geometry equals the printed one: $J_1$, $J_2$,
# $A$, $J_0$, $J_T$, $J$ and the model (14). $J$ is never singular for a target in view, so the
# feed-forward $J^{-1}J_T$ of (23) exists. The features (6) are those of two end points of a
# diameter; a real cylinder's silhouette gives a width that differs by the percentages plotted,
# vanishing only for a far target straight ahead.
