"""The sympy symbols shared by every derivation, with the assumptions of the physical domain.

Conventions (``docs/conventions.md``): world frame with the robot pose ``(x, y, theta)``,
heading counter-clockwise from the world x axis; camera at the mid-axle point C with the optical
axis ``Z_mc`` along the heading and ``X_mc`` to the robot's right; ``phi`` is the target's bearing
from the optical axis (positive to the right) and ``d`` the distance from C to the target's centre.
"""

import sympy as sp

__all__ = [
    "f", "D", "d", "phi", "x_m", "d_m", "e1", "e2", "xd1", "xd2",
    "k1", "k2", "a1", "a2", "b1", "b2", "c1", "c2", "kc1", "kc2",
    "v", "omega", "mu", "vTx", "vTz", "th", "lv", "kv", "lw", "kw", "mu_t1", "mu_t2",
    "t", "robot_x", "robot_y", "heading", "target_x", "target_y",
    "kinematic_gains",
]

# Camera and target geometry: focal length [px], target diameter [m], distance [m], bearing [rad].
f, D, d = sp.symbols("f D d", positive=True)
phi = sp.Symbol("varphi", real=True)

# Image features (4): x_m [px] (any sign), d_m [px] (> 0 for a target in front of the camera).
x_m = sp.Symbol("x_m", real=True)
d_m = sp.Symbol("d_m", positive=True)

# Feature error xi_tilde = xi - xi_d and the desired features xi_d.
e1, e2 = sp.symbols("xitilde_1 xitilde_2", real=True)
xd1 = sp.Symbol("xi_d1", real=True)
xd2 = sp.Symbol("xi_d2", positive=True)

# Gains of K(xi_tilde) (55) and Kc (23).
k1, k2, a1, a2, b1, b2, c1, c2 = sp.symbols("k1 k2 a1 a2 b1 b2 c1 c2", positive=True)
kc1, kc2 = sp.symbols("Kc_1 Kc_2", positive=True)

# Robot velocities mu = [v, omega] and target velocity v_T = [xdot_Tmc, zdot_Tmc] (10).
v, omega = sp.symbols("v omega", real=True)
mu = sp.Matrix([v, omega])
vTx, vTz = sp.symbols("v_Tx v_Tz", real=True)

# Dynamic model parameters theta_1..theta_6 (29) and the compensation gains (32).
th = sp.symbols("theta1:7", real=True)
lv, lw = sp.symbols("l_v l_omega", real=True, nonzero=True)
kv, kw = sp.symbols("k_v k_omega", positive=True)
mu_t1, mu_t2 = sp.symbols("vtilde omegatilde", real=True)

# World-frame motion: robot pose and target position as functions of time.
t = sp.Symbol("t", real=True)
robot_x = sp.Function("x")(t)
robot_y = sp.Function("y")(t)
heading = sp.Function("theta")(t)
target_x = sp.Function("x_T")(t)
target_y = sp.Function("y_T")(t)


def kinematic_gains() -> tuple[sp.Symbol, ...]:
    """The gain symbols of (55) in the order ``k1, k2, a1, a2, b1, b2, c1, c2``."""
    return (k1, k2, a1, a2, b1, b2, c1, c2)
