"""The paper's printed formulas, transcribed exactly as printed, with their equation numbers.

These are the claims under test. They are used only to be compared with the derivations, or to
run the paper's controller "as printed" (the ``printed`` variant of v_xi, (56)). Never edit one to
make a check pass: a printed formula that differs from the derivation is reported as a failure of
the paper's claim, with the derived form.

Equation numbers follow ``docs/conventions.md``; (55) and (56) are unlabelled in the text.
"""

import sympy as sp

from .symbols import (D, a1, a2, b1, b2, c1, c2, d, d_m, e1, e2, f, k1, k2, kc1, kc2, kv, kw, lv,
                      lw, mu_t1, mu_t2, omega, phi, th, v, x_m)

__all__ = [
    "features_6", "J1_8", "J2_9", "A_10", "J0_11", "JT_15", "J_16", "K_55", "v_56", "Kc_23",
    "H_29", "C_29", "F_29", "scalar_model_29", "closed_loop_33", "Vdot_35", "T_32", "eq52_rhs", "eq53_rhs", "eq54_rhs", "gamma_printed",
    "NORMS",
]

sec = sp.sec

# (6): xi = [f tan(phi), f D / (d cos(phi))]^T
features_6 = sp.Matrix([f * sp.tan(phi), f * D / (d * sp.cos(phi))])

# (8): J1 = d(xi_1, xi_2)/d(phi, d)
J1_8 = sp.Matrix([
    [f * sec(phi) ** 2, 0],
    [f * D / d * sec(phi) * sp.tan(phi), -f * D / d ** 2 * sec(phi)],
])

# (9): [phi_dot, d_dot]_R = J2 [v, omega]^T
J2_9 = sp.Matrix([
    [sp.sin(phi) / d, 1],
    [-sp.cos(phi), 0],
])

# (10): v_T = A [phi_dot, d_dot]_T
A_10 = sp.Matrix([
    [d * sp.cos(phi), sp.sin(phi)],
    [-d * sp.sin(phi), sp.cos(phi)],
])

# (11): [phi_dot, d_dot]_T = J0 v_T
J0_11 = sp.Matrix([
    [1 / d * sp.cos(phi), -1 / d * sp.sin(phi)],
    [sp.sin(phi), sp.cos(phi)],
])

# (15): J_T in image features
JT_15 = sp.Matrix([
    [d_m / D, -d_m / D * x_m / f],
    [0, -d_m ** 2 / (D * f)],
])

# (16): J in image features
J_16 = sp.Matrix([
    [d_m * x_m / (f * D), (f ** 2 + x_m ** 2) / f],
    [d_m ** 2 / (D * f), d_m * x_m / f],
])

# (55): K(xi_tilde), with x_m = xi_tilde_1 + xi_d1 and d_m = xi_tilde_2 + xi_d2 as the paper
# writes it in terms of the measured features.
K_55 = sp.diag(
    k1 / ((a1 + sp.Abs(e1)) * (b1 + d_m) * (c1 + sp.Abs(x_m) ** 2)),
    k2 / ((a2 + sp.Abs(e2)) * (b2 + d_m ** 2) * (c2 + sp.Abs(x_m))),
)

# (56): the explicit v_xi of Section 5
v_56 = sp.Matrix([
    k1 * d_m * x_m * e1 / (f * D * (a1 + sp.Abs(e1)) * (b1 + d_m) * (c1 + sp.Abs(x_m) ** 2))
    + k2 * d_m ** 2 * e2 / (f * D * (a2 + sp.Abs(e2)) * (b2 + d_m ** 2) * (c2 + sp.Abs(x_m))),
    k1 * (f ** 2 + x_m ** 2) * e1 / (D * (a1 + sp.Abs(e1)) * (b1 + d_m) * (c1 + sp.Abs(x_m) ** 2))
    + k2 * d_m * x_m * e2 / (f * (a2 + sp.Abs(e2)) * (b2 + d_m ** 2) * (c2 + sp.Abs(x_m))),
])

# (23): Kc > 0; Section 5 uses a diagonal Kc = diag(70, 4).
Kc_23 = sp.diag(kc1, kc2)

# (29): H mu_dot + C(mu) mu + F(mu) mu = mu_r. The paper does not print H, C, F; these are the
# forms of its reference [21] as given in docs/conventions.md, with the scalar model they must reproduce.
H_29 = sp.diag(th[0], th[1])
C_29 = sp.Matrix([[0, -th[2] * omega], [th[2] * omega, 0]])
F_29 = sp.Matrix([[th[3], 0], [0, th[5] + (th[4] - th[2]) * v]])
scalar_model_29 = sp.Matrix([
    th[2] / th[0] * omega ** 2 - th[3] / th[0] * v,        # v_dot without the input v_r / th1
    -th[4] / th[1] * v * omega - th[5] / th[1] * omega,     # omega_dot without omega_r / th2
])

# (33): H mu~_dot + C(mu) mu~ + F(mu) mu~ = -T(mu~), written as the right side of H mu~_dot.
def closed_loop_33(mu_tilde: sp.Matrix) -> sp.Matrix:
    return -C_29 * mu_tilde - F_29 * mu_tilde - T_32


# (35): V_dot = -mu~^T C(mu) mu~ - mu~^T F(mu) mu~ - mu~^T T(mu~)
def Vdot_35(mu_tilde: sp.Matrix) -> sp.Expr:
    return (-(mu_tilde.T * C_29 * mu_tilde) - mu_tilde.T * F_29 * mu_tilde
            - mu_tilde.T * T_32)[0, 0]


# (32): T(mu_tilde) = diag(l_v, l_w) [tgh(k_v/l_v v~), tgh(k_w/l_w w~)]^T
T_32 = sp.Matrix([lv * sp.tanh(kv / lv * mu_t1), lw * sp.tanh(kw / lw * mu_t2)])

# Section 4.6 works with norms and inner products on [0, T]; they are symbols here:
#   Nv = ||v_xi||_2T^2, Nw = ||w||_2T^2, Pvw = <v_xi, w>_T, V0 = V(0), eps = lambda_min(Kc),
#   Nxi = ||xi_tilde||_2T^2, lam = lambda_min(M), M = K^T J J^T K.
NORMS = dict(zip(
    ("Nv", "Nw", "Pvw", "V0", "eps", "Nxi", "lam"),
    sp.symbols("Nv Nw Pvw V0 epsilon Nxi lambda_M", positive=True),
))
NORMS["Pvw"] = sp.Symbol("Pvw", real=True)

# (52): eps ||v||^2 <= <v, w> + (1/2)(1/eps) <w, w> + (eps/2) <v, v> - <v, w> + V(0)
eq52_rhs = (NORMS["Pvw"] + sp.Rational(1, 2) / NORMS["eps"] * NORMS["Nw"]
            + NORMS["eps"] / 2 * NORMS["Nv"] - NORMS["Pvw"] + NORMS["V0"])

# (53): ||v_xi||_2T^2 <= (1/eps^2) ||w||_2T^2 + V(0)
eq53_rhs = NORMS["Nw"] / NORMS["eps"] ** 2 + NORMS["V0"]

# (54): ||xi_tilde||_2T^2 <= 1/(lambda_min(M) eps^2) ||w||_2T^2 + V(0)
eq54_rhs = NORMS["Nw"] / (NORMS["lam"] * NORMS["eps"] ** 2) + NORMS["V0"]

# Text after (54): gamma = 1 / (eps sqrt(lambda_min(M)))
gamma_printed = 1 / (NORMS["eps"] * sp.sqrt(NORMS["lam"]))
