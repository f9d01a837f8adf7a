"""Section 4.6: robustness to target-velocity estimation errors, the L2-gain argument (45)-(54).

Norms and inner products on [0, T] are positive symbols (``paper.NORMS``); the algebra of each
step is redone by sympy and compared with the printed step.
"""

from collections.abc import Mapping, Sequence
from typing import Any

import mpmath
import sympy as sp

from . import paper
from .paper_numbers import PAPER_CAMERA, PAPER_GAINS, PAPER_KC
from .kinematic import numbers, passivity_output, xi_tilde
from .symbols import d_m, x_m
from .claims import check, show, symbolic
from .verdict import Verdict
from .vision import image_jacobian

__all__ = ["completed_square_bound", "feature_error_bound", "implication_region",
           "paper_lambda_M"]

N = paper.NORMS
Nv, Nw, Pvw, V0, eps, Nxi, lam = (N[k] for k in ("Nv", "Nw", "Pvw", "V0", "eps", "Nxi", "lam"))


def completed_square_bound() -> tuple[sp.Expr, sp.Expr]:
    """(51) plus the completed square, solved for ||v||^2: returns ((52) right side, bound)."""
    square = sp.Rational(1, 2) * (Nw / eps - 2 * Pvw + eps * Nv)   # <w/sqrt(e) - sqrt(e) v, .>/2
    rhs52 = Pvw + V0 + square                                        # (51) right side + square
    # eps Nv <= rhs52 is linear in Nv with coefficient eps - eps/2 > 0: the direction is kept.
    bound = sp.solve(sp.Eq(eps * Nv, rhs52), Nv)[0]
    return sp.expand(rhs52), sp.expand(bound)


def feature_error_bound(v_bound: sp.Expr) -> sp.Expr:
    """||xi~||^2 <= ||v||^2 / lambda_min(M) with ||v||^2 bounded by ``v_bound``."""
    return sp.expand(v_bound / lam)


def implication_region(printed: sp.Expr, derived: sp.Expr, variable: sp.Symbol,
                       given: Mapping[Any, Any] | None = None) -> sp.Set:
    """Where ``printed >= derived`` holds for all values of the other positive symbols.

    Both sides are linear in the norms ||w||^2 and V(0); the printed bound follows from the
    derived one for every trajectory exactly where each coefficient of the difference is >= 0.
    Returns the set of ``variable`` (a sympy Set, after substituting ``given``).
    """
    diff = sp.expand((printed - derived).subs(given or {}))
    norms = [s for s in (Nw, V0) if diff.has(s)]
    coefficients = [diff.coeff(s) for s in norms] + [diff.subs({s: 0 for s in norms})]
    region = sp.Interval.open(0, sp.oo)
    for c in coefficients:
        region = region.intersect(sp.solve_univariate_inequality(
            sp.simplify(c) >= 0, variable, relational=False))
    return region


def paper_lambda_M(xi_error: Sequence[float] = (0.0, 0.0),
                   xi_d: Sequence[float] = (0.0, 270.0)) -> float:
    """lambda_min(M), M = K^T J J^T K, at a feature error with the paper's gains (exact J)."""
    K = paper.K_55
    J = image_jacobian()
    M = K.T * J * J.T * K
    values = numbers(M.free_symbols, {**PAPER_GAINS, **PAPER_CAMERA})
    point = {x_m: xi_error[0] + xi_d[0], d_m: xi_error[1] + xi_d[1],
             xi_tilde[0]: xi_error[0], xi_tilde[1]: xi_error[1]}
    Mn = sp.Matrix(M.subs(values).subs(point)).evalf(30)
    with mpmath.workdps(30):
        eig = mpmath.eigsy(mpmath.matrix(Mn.tolist()))[0]
        return float(min(eig))


def _counterexample_53(printed_rhs, epsilon):
    """(51) at equality with v, w aligned (<v, w> = ||v|| ||w||) and (53) violated, if any."""
    for b2 in (0.0, 1.0, 100.0, 1e4, 1e6):
        b, V = mpmath.sqrt(b2), mpmath.mpf(1)
        a = (b + mpmath.sqrt(b2 + 4 * epsilon * V)) / (2 * epsilon)       # eps a^2 = a b + V0
        rhs = printed_rhs.subs({Nw: b2, V0: 1, eps: epsilon})
        if a ** 2 > rhs:
            return (f"eps = {epsilon}, V(0) = 1, ||w||^2 = {b2:g}, v parallel to w: (51) holds with "
                    f"equality at ||v||^2 = {mpmath.nstr(a ** 2, 8)} > (53) right side "
                    f"{float(rhs):.8g}")
    return None


# --------------------------------------------------------------------------- checks

@check("robustness.eq53")
def check_eq53(printed52: sp.Expr = paper.eq52_rhs, printed53: sp.Expr = paper.eq53_rhs,
               paper_eps: float = min(PAPER_KC)) -> Verdict:
    rhs52, bound = completed_square_bound()
    if sp.expand(printed52 - rhs52) != 0:
        return symbolic("robustness.eq53", "fail",
                        "(52) is not (51) plus the completed square",
                        derived=show(rhs52), printed=show(sp.expand(printed52)))
    if sp.expand(printed53 - bound) == 0:
        return symbolic("robustness.eq53", "pass", "(53) follows from (52)",
                        derived=show(bound))
    region = implication_region(printed53, bound, eps)
    detail = dict(derived=f"||v||^2 <= {sp.sstr(bound)}", printed=f"||v||^2 <= {sp.sstr(printed53)}",
                  step_52="(52) = (51) + completed square: holds",
                  corrected="||v_xi||_2T^2 <= ||w||_2T^2 / eps^2 + 2 V(0) / eps",
                  condition=f"printed (53) follows from the derived bound iff eps in {region}")
    example = _counterexample_53(printed53, mpmath.mpf(1))
    if example:
        detail["counterexample"] = example + " (so (51) alone does not give (53) for eps < 2)"
    if region == sp.EmptySet:
        return symbolic("robustness.eq53", "fail",
                        "(53) does not follow from (52) for any eps", **detail)
    holds_for_paper = bool(region.contains(paper_eps))
    detail["paper"] = (f"eps = lambda_min(Kc) = {paper_eps:g}: "
                       f"{'inside' if holds_for_paper else 'outside'} that range")
    return symbolic(
        "robustness.eq53", "conditional" if holds_for_paper else "fail",
        "(52) is right, but simplifying it gives 2 V(0)/eps, not V(0): printed (53) holds only "
        "for eps = lambda_min(Kc) >= 2" + (" (the paper's eps = 4 is)" if holds_for_paper else ""),
        **detail)


@check("robustness.eq54")
def check_eq54(printed53: sp.Expr = paper.eq53_rhs, printed54: sp.Expr = paper.eq54_rhs,
               paper_eps: float = min(PAPER_KC)) -> Verdict:
    v_xi = passivity_output()
    K, J = paper.K_55, image_jacobian()
    M = K.T * J * J.T * K
    quad = sp.expand((v_xi.T * v_xi)[0, 0] - (xi_tilde.T * M * xi_tilde)[0, 0])
    if quad != 0 and sp.simplify(quad) != 0:
        return symbolic("robustness.eq54", "fail", "||v_xi||^2 != xi~^T M xi~",
                        residual=sp.sstr(quad))
    derived = feature_error_bound(printed53)
    if sp.expand(printed54 - derived) == 0:
        return symbolic("robustness.eq54", "pass", "(54) follows from (53)",
                        derived=show(derived))
    region = implication_region(printed54, derived, lam)
    corrected_chain = feature_error_bound(completed_square_bound()[1])
    lam_goal = paper_lambda_M()
    detail = dict(
        step="||v_xi||^2 = xi~^T M xi~ >= lambda_min(M) ||xi~||^2 pointwise: holds (exact identity)",
        derived=f"||xi~||^2 <= {sp.sstr(derived)} (from printed (53))",
        printed=f"||xi~||^2 <= {sp.sstr(printed54)}",
        corrected=(f"||xi~||_2T^2 <= {sp.sstr(corrected_chain)} with lambda_M = inf over [0, T] of "
                   "lambda_min(M(t)) (M varies along the trajectory)"),
        condition=f"printed (54) follows from (53) iff lambda_min(M) in {region}",
        paper=(f"paper's gains at xi~ = 0, xi_d = (0, 270) px: lambda_min(M) = {lam_goal:.3e}"),
    )
    if region == sp.EmptySet:
        return symbolic("robustness.eq54", "fail", "(54) does not follow from (53)", **detail)
    holds = bool(region.contains(lam_goal))
    return symbolic(
        "robustness.eq54", "conditional" if holds else "fail",
        "dividing (53) by lambda_min(M) divides V(0) too: printed (54) needs lambda_min(M) >= 1, "
        f"and the paper's gains give {lam_goal:.2e}" if not holds else
        "printed (54) follows for the paper's gains", **detail)


@check("robustness.gamma")
def check_gamma(printed: sp.Expr = paper.gamma_printed) -> Verdict:
    bound = feature_error_bound(completed_square_bound()[1])
    gamma_sq = sp.Poly(bound, Nw).coeffs()[0]
    bias = sp.expand(bound - gamma_sq * Nw)
    derived = sp.sqrt(gamma_sq)
    if sp.simplify(derived - printed) != 0:
        return symbolic("robustness.gamma", "fail",
                        f"gamma differs from the derived {sp.sstr(derived)}",
                        derived=sp.sstr(derived), printed=sp.sstr(printed))
    return symbolic(
        "robustness.gamma", "conditional",
        "gamma = 1/(eps sqrt(lambda_min(M))) is right, with a bias term (45) omits and "
        "lambda_min(M) taken as its infimum along the trajectory",
        derived=sp.sstr(derived), printed=sp.sstr(printed),
        bias=f"||xi~||^2 <= gamma^2 ||w||^2 + {sp.sstr(bias)}",
        condition=("(45) without a bias holds only for V(0) = 0 (xi~(0) = 0); lambda_M = "
                   "inf_t lambda_min(K^T J J^T K) > 0 needs the target at bounded distance "
                   "(d_m bounded away from 0) and bounded |xi~|, since K_ii ~ 1/|xi~_i|"),
    )


#: This section's checks in report order (read by :mod:`.checks`).
ROBUSTNESS_CHECKS = (check_eq53, check_eq54, check_gamma)
