"""Every symbolic check fed a wrong formula (a flipped sign, f and D swapped, a dropped term)
must say ``fail``; where the paper's claim fails, the check fed the right formula must pass."""

import pytest
import sympy as sp

from derivations import dynamics, kinematic, paper, robustness, vision
from derivations.symbols import D, a1, a2, d, d_m, e1, e2, f, k1, k2, phi, th, x_m
from derivations.checks import CLAIM_IDS


def swap_f_D(expr):
    tmp = sp.Symbol("tmp", positive=True)
    return expr.subs(f, tmp).subs(D, f).subs(tmp, D)


def flip(matrix, i, j):
    out = sp.Matrix(matrix)
    out[i, j] = -out[i, j]
    return out


def replace(matrix, i, j, value):
    out = sp.Matrix(matrix)
    out[i, j] = value
    return out


EXACT_K = sp.diag(k1 / (a1 + sp.Abs(e1)), k2 / (a2 + sp.Abs(e2)))
N = paper.NORMS

MUTATIONS = {
    "vision.features": [("sign", lambda: vision.check_features(flip(paper.features_6, 0, 0))),
                        ("cos-sin", lambda: vision.check_features(
                            paper.features_6.subs(sp.cos(phi), sp.sin(phi))))],
    "vision.J1": [("sign", lambda: vision.check_J1(flip(paper.J1_8, 1, 1))),
                  ("f-D", lambda: vision.check_J1(swap_f_D(paper.J1_8)))],
    "vision.J2": [("dropped", lambda: vision.check_J2(replace(paper.J2_9, 0, 1, 0))),
                  ("sign", lambda: vision.check_J2(flip(paper.J2_9, 1, 0)))],
    "vision.A": [("sign", lambda: vision.check_A(flip(paper.A_10, 1, 0)))],
    "vision.J0": [("sign", lambda: vision.check_J0(flip(paper.J0_11, 0, 1))),
                  ("transpose", lambda: vision.check_J0(paper.J0_11.T))],
    "vision.JT": [("f-D", lambda: vision.check_JT(swap_f_D(paper.JT_15))),
                  ("sign", lambda: vision.check_JT(flip(paper.JT_15, 1, 1)))],
    "vision.J": [("dropped", lambda: vision.check_J(replace(paper.J_16, 0, 1, f))),
                 ("f-D", lambda: vision.check_J(swap_f_D(paper.J_16)))],
    "vision.model": [("sign", lambda: vision.check_vision_model(J=flip(paper.J_16, 1, 0))),
                     ("f-D", lambda: vision.check_vision_model(JT=swap_f_D(paper.JT_15)))],
    "vision.J_invertible": [
        ("dropped", lambda: vision.check_J_invertible(replace(paper.J_16, 0, 1, x_m ** 2 / f))),
        ("sign-change", lambda: vision.check_J_invertible(
            replace(paper.J_16, 1, 1, d_m * x_m / f + x_m)))],
    "vision.Jinv_JT": [("sign", lambda: vision.check_Jinv_JT(JT=flip(paper.JT_15, 0, 1)))],
    "kinematic.storage": [("negative", lambda: kinematic.check_storage(
        sp.diag(-paper.K_55[0, 0], paper.K_55[1, 1])))],
    "kinematic.passivity_identity": [("no-transpose", lambda: kinematic.check_passivity_identity(
        output=vision.image_jacobian() * paper.K_55 * kinematic.xi_tilde))],
    "kinematic.v_printed": [("sign", lambda: kinematic.check_v_printed(
        flip(kinematic.passivity_output(), 1, 0)))],
    "kinematic.v_bounded": [("dropped", lambda: kinematic.check_v_bounded(
        output=kinematic.passivity_output().subs(sp.Abs(e1), 0), samples=50))],
    "kinematic.closed_loop": [("sign", lambda: kinematic.check_kinematic_closed_loop(
        law=lambda nu: -paper.Kc_23 * nu + vision.feedforward_matrix() * kinematic.v_T))],
    "kinematic.v_zero_implies_error_zero": [("dropped", lambda:
                                             kinematic.check_v_zero_implies_error_zero(
        K=replace(paper.K_55, 1, 1, paper.K_55[1, 1] * x_m)))],
    "dynamics.model": [("sign", lambda: dynamics.check_dynamic_model(C=paper.C_29.T))],
    "dynamics.C_skew": [("symmetric", lambda: dynamics.check_C_skew(
        replace(paper.C_29, 0, 1, th[2] * sp.Symbol("omega", real=True))))],
    "dynamics.F_pd": [
        ("weak-damping", lambda: dynamics.check_F_pd(
            parameters={"weak": (0.3, 0.3, 0.0, 1.0, -0.1, 0.05)})),
        ("asymmetric", lambda: dynamics.check_F_pd(F=replace(paper.F_29, 0, 1, th[2])))],
    "dynamics.closed_loop": [("sign", lambda: dynamics.check_dynamic_closed_loop(
        law=lambda r, rd: dynamics.compensation_law(r, rd, T=-paper.T_32)))],
    "dynamics.Vdot": [("sign", lambda: dynamics.check_Vdot(
        printed=paper.Vdot_35(dynamics.mu_tilde)
        + 2 * (dynamics.mu_tilde.T * paper.T_32)[0, 0]))],
    "dynamics.T_sector": [("sign", lambda: dynamics.check_T_sector(T=-paper.T_32))],
    "robustness.eq53": [
        ("sign-52", lambda: robustness.check_eq53(printed52=paper.eq52_rhs - 2 * N["Pvw"])),
        ("dropped-53", lambda: robustness.check_eq53(printed53=N["V0"]))],
    "robustness.eq54": [("dropped", lambda: robustness.check_eq54(printed54=N["V0"]))],
    "robustness.gamma": [("power", lambda: robustness.check_gamma(
        printed=1 / (N["eps"] * N["lam"])))],
}

CASES = [pytest.param(claim_id, fn, id=f"{claim_id}-{name}")
         for claim_id, muts in MUTATIONS.items() for name, fn in muts]


def test_every_check_has_a_mutation():
    assert set(MUTATIONS) == set(CLAIM_IDS)


@pytest.mark.parametrize("claim_id, run", CASES)
def test_wrong_formula_fails(claim_id, run):
    verdict = run()
    assert verdict.id == claim_id
    assert verdict.status == "fail", verdict.summary


# Where the paper's claim fails, the same check passes on the derived (right) statement.
RIGHT = {
    "kinematic.storage": lambda: kinematic.check_storage(EXACT_K),
    "kinematic.storage-repaired": lambda: kinematic.check_storage(kinematic.repaired_gain_matrix()),
    "kinematic.passivity_identity": lambda: kinematic.check_passivity_identity(
        output=kinematic.passivity_output(EXACT_K), K=EXACT_K),
    "kinematic.v_printed": lambda: kinematic.check_v_printed(kinematic.passivity_output()),
    "robustness.eq53": lambda: robustness.check_eq53(
        printed53=robustness.completed_square_bound()[1]),
    "robustness.eq54": lambda: robustness.check_eq54(
        printed54=N["Nw"] / (N["lam"] * N["eps"] ** 2) + N["V0"] / N["lam"]),
}


@pytest.mark.parametrize("claim_id", list(RIGHT))
def test_right_formula_passes(claim_id):
    assert RIGHT[claim_id]().status == "pass"


def test_eq53_condition_boundary():
    """Printed (53) follows for eps >= 2 and not below: conditional at 4, fail at 1.5."""
    assert robustness.check_eq53(paper_eps=4.0).status == "conditional"
    assert robustness.check_eq53(paper_eps=2.0).status == "conditional"
    assert robustness.check_eq53(paper_eps=1.5).status == "fail"


def test_F_pd_speed_boundary():
    """Set 2 keeps F > 0 up to v = th6 / (th3 - th5) = 14.94 m/s."""
    assert dynamics.check_F_pd(max_speed=14.9).status == "conditional"
    assert dynamics.check_F_pd(max_speed=15.0).status == "fail"


def test_jacobians_three_ways():
    """J from sympy closed form, from differentiating the features directly, and finite differences."""
    import numpy as np

    J = vision.image_jacobian()
    point = {f: 850.0, D: 0.2, x_m: 120.0, d_m: 200.0}
    direct = vision.direct_feature_rate()
    phi0, d0 = np.arctan(120 / 850), 0.2 * np.hypot(850, 120) / 200
    numbers = {f: 850.0, D: 0.2, phi: phi0, d: d0, sp.Symbol("theta", real=True): 0.3,
               sp.Symbol("v_Tx", real=True): 0.0, sp.Symbol("v_Tz", real=True): 0.0}
    for col, (vel, om) in enumerate(((1.0, 0.0), (0.0, 1.0))):
        rate = direct.subs({sp.Symbol("v", real=True): vel, sp.Symbol("omega", real=True): om})
        got = np.array(rate.subs(numbers).evalf(), dtype=float).ravel()
        assert np.allclose(got, np.array(J[:, col].subs(point), dtype=float).ravel(), rtol=1e-10)
    # finite differences of the features (6) along the unicycle, target fixed
    xi = sp.lambdify((phi, d), vision.features_from_projection().subs({f: 850.0, D: 0.2}))
    J2 = sp.lambdify((phi, d), vision.robot_polar_jacobian())
    h = 1e-6
    for col in range(2):
        rate = np.array(J2(phi0, d0), dtype=float)[:, col]
        fd = (np.array(xi(phi0 + h * rate[0], d0 + h * rate[1]), dtype=float)
              - np.array(xi(phi0 - h * rate[0], d0 - h * rate[1]), dtype=float)).ravel() / (2 * h)
        assert np.allclose(fd, np.array(J[:, col].subs(point), dtype=float).ravel(), rtol=1e-6)
