"""Sections 4.1-4.3: storage function, passivity of the vision system, kinematic controller.

The gain matrix K(xi_tilde) is the paper's design choice (55); it is taken as printed and the
consequences are derived from it. In (55) the measured features appear through
x_m = xi_tilde_1 + xi_d1 and d_m = xi_tilde_2 + xi_d2.
"""

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import mpmath
import numpy as np
import sympy as sp
from sympy.calculus.util import maximum

from .paper_numbers import PAPER_CAMERA, PAPER_GAINS, PAPER_XI_D
from . import paper
from .equality import (PHYSICAL, compare, evaluate, positive_definite, quadratic_form,
                       sample_point, sign_definite)
from .symbols import D, d_m, e1, e2, f, kc1, kc2, mu, vTx, vTz, x_m, xd1, xd2
from .claims import check, from_comparison, show, symbolic
from .verdict import Verdict
from .vision import feedforward_matrix, image_jacobian, target_jacobian

__all__ = [
    "PAPER_NUMBERS", "feature_substitution", "passivity_output", "storage_curl",
    "repaired_gain_matrix",
    "storage_line_integral", "kinematic_law", "closed_loop_error_rate", "output_bound",
]

#: Section 5 numbers by symbol name (xi_d of experiment 1).
PAPER_NUMBERS = {**PAPER_CAMERA, "xi_d1": PAPER_XI_D[0], "xi_d2": PAPER_XI_D[1]}

v_T = sp.Matrix([vTx, vTz])
xi_tilde = sp.Matrix([e1, e2])


def numbers(symbols: Iterable[sp.Symbol], values: Mapping[str, Any]) -> dict[sp.Symbol, Any]:
    """``{symbol: value}`` for the symbols named in ``values``."""
    by_name = {s.name: s for s in symbols}
    return {by_name[k]: v for k, v in values.items() if k in by_name}


def feature_substitution() -> dict[sp.Symbol, sp.Expr]:
    """x_m = xi_tilde_1 + xi_d1, d_m = xi_tilde_2 + xi_d2."""
    return {x_m: e1 + xd1, d_m: e2 + xd2}


def repaired_gain_matrix() -> sp.Matrix:
    """K of (55) with the measured features frozen at the goal (x_m -> xi_d1, d_m -> xi_d2):
    K11 then depends on xi_tilde_1 alone and K22 on xi_tilde_2 alone, so eta^T K(eta) d eta is
    exact and (19) is a storage function (the repair kinematic.storage proposes)."""
    return paper.K_55.subs({x_m: xd1, d_m: xd2})


def passivity_output(K: sp.Matrix = paper.K_55, J: sp.Matrix | None = None) -> sp.Matrix:
    """(21): v_xi = J^T K(xi_tilde) xi_tilde, with the derived J."""
    J = image_jacobian() if J is None else J
    return J.T * K * xi_tilde


def storage_curl(K: sp.Matrix = paper.K_55) -> sp.Expr:
    """d(K11 eta1)/d eta2 - d(K22 eta2)/d eta1: zero iff eta^T K(eta) d eta is exact (19)."""
    form = (K * xi_tilde).subs(feature_substitution())
    return sp.together(sp.diff(form[0], e2) - sp.diff(form[1], e1))


def storage_is_exact(K: sp.Matrix = paper.K_55) -> bool:
    """Whether the curl of (19)'s integrand vanishes: exactly, or at every seeded point of the
    domain with d_m = xi_tilde_2 + xi_d2 > 0 (the curl carries sign() terms from |.|)."""
    curl = storage_curl(K)
    if curl == 0:
        return True
    domain = PHYSICAL.with_constraint(_width_positive)
    return compare(curl, sp.Integer(0), domain=domain, exact=False).equal is True


def _width_positive(point):
    return point.get(e2, 0) + point.get(xd2, 1) > 1


def storage_line_integral(K: sp.Matrix, point: Sequence[float],
                          path: Sequence[tuple[float, float]],
                          values: Mapping[sp.Symbol, Any]) -> mpmath.mpf:
    """Line integral (19) of eta^T K(eta) d eta from 0 to ``point`` along a polygonal ``path``.

    ``path`` lists the intermediate vertices; ``values`` gives numbers to every other symbol.
    """
    form = (K * xi_tilde).subs(feature_substitution()).subs(values)
    integrand = [sp.lambdify((e1, e2), c, modules="mpmath") for c in form]
    vertices = [(0, 0), *path, tuple(point)]
    total = mpmath.mpf(0)
    with mpmath.workdps(30):
        for (p0, p1) in zip(vertices[:-1], vertices[1:]):
            dx = [mpmath.mpf(p1[i]) - p0[i] for i in range(2)]

            def along(s, p0=p0, dx=dx):
                y = [p0[i] + s * dx[i] for i in range(2)]
                return integrand[0](*y) * dx[0] + integrand[1](*y) * dx[1]
            total += mpmath.quad(along, [0, 1])
    return total


def kinematic_law(v_xi: sp.Matrix, Kc: sp.Matrix = paper.Kc_23) -> sp.Matrix:
    """(23): mu_ref = -Kc v_xi - J^-1 J_T v_T."""
    return -Kc * v_xi - feedforward_matrix() * v_T


def closed_loop_error_rate(v_xi: sp.Matrix, Kc: sp.Matrix = paper.Kc_23) -> sp.Matrix:
    """xi_tilde_dot = J mu_ref + J_T v_T under perfect velocity tracking (14), (23)."""
    return (image_jacobian() * kinematic_law(v_xi, Kc) + target_jacobian() * v_T).applyfunc(
        sp.simplify)


# --------------------------------------------------------------------------- checks

def definiteness(K: sp.Matrix) -> list[str]:
    """The signs that decide whether K(xi_tilde) > 0 on the physical domain (d_m > 0 is part of
    it): of K11 and K22 for a diagonal K, else of the leading minors of its symmetric part
    (:func:`~.equality.sign_definite`'s words: "positive" for each when it is proved)."""
    if K[0, 1] == 0 and K[1, 0] == 0:
        return [sign_definite(K[i, i], PHYSICAL)[0] for i in range(2)]
    sym = (K + K.T) / 2
    return [sign_definite(sym[0, 0], PHYSICAL)[0],
            sign_definite(sp.together(sym.det()), PHYSICAL)[0]]


def undefined_point(K: sp.Matrix, samples: int = 400, seed: int = 3) -> tuple[str, str] | None:
    """("not real" | "not finite", point as text) for a point of the physical domain where an
    entry of K is not real (found at a seeded point) or not finite (its denominator vanishes:
    at a seeded point, or by bisection between two seeded points where it changes sign); None
    where none is found."""
    for entry in K:
        if entry == 0:
            continue
        word, where = sign_definite(entry, PHYSICAL, samples=samples, seed=seed)
        if word == "not real":
            return "not real", where
        den = sp.denom(sp.together(entry))
        if den.is_number:
            continue
        word, where = sign_definite(den, PHYSICAL, samples=samples, seed=seed)
        if word == "zero":
            return "not finite", where
        if word == "sign change":
            return "not finite", _bisect_zero(den, seed, samples)
    return None


def _bisect_zero(den, seed, samples):
    """A point between two seeded points of opposite sign of ``den`` where it is (nearly) zero."""
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(samples):
        point = sample_point(den.free_symbols, PHYSICAL, rng)
        values.append((point, getattr(evaluate(den, point), "real", 0)))
    a = next(p for p, v in values if v > 0)
    b = next(p for p, v in values if v < 0)
    for _ in range(80):
        m = {n: (a[n] + b[n]) / 2 for n in a}
        if getattr(evaluate(den, m), "real", 0) > 0:
            a = m
        else:
            b = m
    return ", ".join(f"{n}={float(a[n]):.6g}" for n in sorted(a, key=str))


@check("kinematic.storage")
def check_storage(K: sp.Matrix = paper.K_55, point: tuple[float, float] = (60.0, -40.0),
                  values: Mapping[str, Any] | None = None,
                  what: str = "K from (55)") -> Verdict:
    """Is (19) a positive definite function of xi_tilde alone (path independent)?

    ``values``: {name: number} of the gains and of f, D, xi_d1, xi_d2 for the worked
    counterexample (default the paper's); ``what`` names K in the summary."""
    undefined = undefined_point(K)
    if undefined:
        what, where = undefined
        return symbolic("kinematic.storage", "fail",
                        f"K(xi_tilde) is {what} at {where}, a point of the physical "
                        "domain, so (19) is not a storage function there", K=show(K),
                        point=where)
    positive = definiteness(K)
    curl = storage_curl(K)
    paper_numbers = values is None
    given = {**PAPER_GAINS, **PAPER_NUMBERS} if values is None else values
    values = numbers(K.free_symbols | {xd1, xd2, f, D}, given)
    if any(p not in ("positive", "unknown") for p in positive):
        return symbolic("kinematic.storage", "fail",
                        "K(xi_tilde) is not positive definite on the physical domain, so (19) "
                        "is not a positive definite storage function",
                        K=show(K), diagonal_sign=", ".join(positive))
    if "unknown" in positive:
        return symbolic("kinematic.storage", "inconclusive",
                        "K(xi_tilde) > 0 is not proved (no sign change at the seeded points of "
                        "the physical domain), so (19) is not proved positive definite",
                        K=show(K), diagonal_sign=", ".join(positive))
    if storage_is_exact(K):
        return symbolic("kinematic.storage", "pass",
                        "eta^T K(eta) d eta is exact and K > 0: (19) is a positive definite "
                        "function of xi_tilde, independent of the path", K=show(K), curl="0")
    via_1_first = storage_line_integral(K, point, [(point[0], 0)], values)
    via_2_first = storage_line_integral(K, point, [(0, point[1])], values)
    straight = storage_line_integral(K, point, [], values)
    return symbolic(
        "kinematic.storage", "fail",
        f"with {what} the integrand of (19) is not an exact form: V depends on the "
        "integration path, so it is not a function of xi_tilde and V_dot = xi~^T K xi~_dot fails",
        K=show(K), curl=sp.sstr(curl),
        counterexample=(f"xi_tilde = {point} px, "
                        + ("paper gains, xi_d = (0, 270)" if paper_numbers else
                           f"the scenario's gains, xi_d = ({given['xi_d1']:g}, "
                           f"{given['xi_d2']:g})")
                        + ": V = "
                        f"{mpmath.nstr(via_1_first, 12)} along xi1 then xi2, "
                        f"{mpmath.nstr(via_2_first, 12)} along xi2 then xi1, "
                        f"{mpmath.nstr(straight, 12)} along the straight segment"),
        condition=("(19) is path independent iff d(K11 eta1)/d eta2 = d(K22 eta2)/d eta1; for a "
                   "diagonal K that holds when K11 depends on eta1 only and K22 on eta2 only"),
        corrected=("take K11 = K11(xi_tilde_1), K22 = K22(xi_tilde_2), e.g. (55) with d_m and x_m "
                   "frozen at xi_d; then V = sum_i int_0^xi_i K_ii(s) s ds is positive definite"),
    )


@check("kinematic.passivity_identity")
def check_passivity_identity(output: sp.Matrix | None = None, K: sp.Matrix = paper.K_55,
                             what: str = "(55)") -> Verdict:
    """(20)-(22): xi~^T K (J mu + J_T v_T) = v_xi^T (mu + J^-1 J_T v_T), and what (22) needs."""
    v_xi = passivity_output(K) if output is None else output
    J, JT = image_jacobian(), target_jacobian()
    lhs = (xi_tilde.T * K * (J * mu + JT * v_T))[0, 0]                 # (20) integrand
    rhs = (v_xi.T * (mu + J.inv() * JT * v_T))[0, 0]                   # (22) integrand
    cmp = compare(lhs, rhs)
    if cmp.equal is not True:
        return from_comparison("kinematic.passivity_identity",
                               "supply v_xi^T (mu + J^-1 J_T v_T) of (22)", lhs, rhs, cmp)
    curl = storage_curl(K)
    signs = definiteness(K)
    if any(word != "positive" for word in signs):
        return symbolic(
            "kinematic.passivity_identity", "conditional",
            "the identity xi~^T K xi~_dot = v_xi^T (mu + J^-1 J_T v_T) holds, but (22) also "
            f"needs (19) to be a storage function, and {what} is not proved positive definite",
            compared=cmp.describe(),
            condition=("K(xi_tilde) > 0 on the physical domain (see kinematic.storage); the "
                       f"signs that decide it: {', '.join(signs)}"))
    if storage_is_exact(K):
        return symbolic("kinematic.passivity_identity", "pass",
                        "xi~^T K xi~_dot = v_xi^T (mu + J^-1 J_T v_T) and (19) is a storage "
                        "function: (22) holds", compared=cmp.describe())
    return symbolic(
        "kinematic.passivity_identity", "conditional",
        "the identity xi~^T K xi~_dot = v_xi^T (mu + J^-1 J_T v_T) holds, but (22) also needs "
        f"V_dot = xi~^T K xi~_dot, which {what} breaks",
        compared=cmp.describe(),
        condition=(f"K(eta) d eta exact (see kinematic.storage); with {what} the curl is "
                   f"{sp.sstr(curl)}"),
        corrected=("with the straight-segment V_line of (19), int_0^T v_xi^T (mu + J^-1 J_T v_T) dt "
                   "= V_line(T) - V_line(0) + int_0^T (xi~^T K - grad V_line) xi~_dot dt; the last "
                   "term has no sign"),
    )


@check("kinematic.v_printed")
def check_v_printed(printed: sp.Matrix = paper.v_56, K: sp.Matrix = paper.K_55) -> Verdict:
    """(56) against J^T K(xi_tilde) xi_tilde from (21) and (55), entry by entry."""
    derived = passivity_output(K)
    cmp = compare(derived, printed)
    extra = {}
    if cmp.equal is False and cmp.entry is not None:
        i = cmp.entry[0]
        extra["difference"] = f"printed - derived, entry {i}: " + sp.sstr(
            sp.factor(sp.simplify(printed[i] - derived[i])))
    return from_comparison("kinematic.v_printed", "v_xi (56)", derived,
                           printed, cmp, **extra)


def _group_by_variable(term, variables):
    """Split a product into {variable: factor} (factors with one variable) and a constant."""
    groups, const = {}, sp.Integer(1)
    for factor in sp.Mul.make_args(sp.factor(term)):
        hit = [x for x in variables if factor.has(x)]
        if not hit:
            const *= factor
        elif len(hit) == 1:
            groups[hit[0]] = groups.get(hit[0], sp.Integer(1)) * factor
        else:
            return None, None
    return groups, const


def _sup_abs(expr, var, positive_only):
    """sup over the variable's range of |expr| (the variable real, or positive)."""
    u = sp.Symbol("u", nonnegative=True)
    branches = [expr.subs(var, u)] if positive_only else [expr.subs(var, u), expr.subs(var, -u)]
    sups = []
    for g in branches:
        g = sp.simplify(g)
        sups.append(sp.Max(maximum(g, u, sp.Interval(0, sp.oo)),
                           -sp.calculus.util.minimum(g, u, sp.Interval(0, sp.oo))))
    return sp.simplify(sp.Max(*sups))


def output_bound(v_xi: sp.Matrix) -> list[sp.Expr] | None:
    """A symbolic bound on |v_xi_i| over all features: sum over terms of the product of the
    sups of the single-variable factors (the coupling x_m = xi_1 + xi_d1 only lowers it)."""
    variables = (e1, e2, x_m, d_m)
    bounds = []
    for entry in v_xi:
        total = sp.Integer(0)
        for term in sp.Add.make_args(sp.expand(entry, deep=False, mul=False)):
            groups, const = _group_by_variable(term, variables)
            if groups is None:
                return None
            b = sp.Abs(const)
            for var, factor in groups.items():
                b *= _sup_abs(factor, var, positive_only=(var == d_m))
            total += b
        bounds.append(sp.simplify(total))
    return bounds


def _radial_base(base):
    """(c0, a, b, d) where ``base`` = c0 + a xi~1^2 + b xi~1 xi~2 + d xi~2^2 with c0 >= 0 and a
    positive definite form (a > 0, 4ad - b^2 > 0), coefficients free of xi~ (an elliptic
    radius), else None."""
    form = quadratic_form(base, e1, e2)
    if form is None:
        return None
    c0, a, b, d = form
    if positive_definite(a, b, d) and c0.is_nonnegative:
        return c0, a, b, d
    return None


def _sup_radial(n, c0, ex):
    """sup over rho >= 0 of rho^n (c0 + rho^2)^ex (n >= 0), or None where it is infinite."""
    half = sp.Rational(n, 2)
    ex = sp.nsimplify(ex, rational=True)      # 1.5 of a user's formula compared exactly as 3/2
    if ex >= 0:
        return sp.Integer(1) if n == 0 and ex == 0 else None
    m = -ex
    if half > m or (n == 0 and c0 == 0) or (0 < half < m and c0 == 0):
        return None
    if n == 0:
        return c0 ** ex
    if half == m:
        return sp.Integer(1)                      # (rho^2 / (c0 + rho^2))^m < 1, -> 1
    t_star = half * c0 / (m - half)                # where d/dt [t^(n/2) (c0 + t)^ex] = 0
    return t_star ** half * (c0 + t_star) ** ex


def polar_output_bound(v_xi: sp.Matrix) -> tuple[list[sp.Expr], sp.Matrix] | None:
    """A bound on |v_xi_i| over all features for an output whose xi~-dependence, once the
    features are written as x_m = xi~1 + xi_d1, d_m = xi~2 + xi_d2, is polynomial times powers
    of one elliptic radius c0 + rho^2, rho^2 = xi~^T Q xi~ with Q > 0 (a K that is a function of
    a weighted norm of xi~, e.g. k/(a + (xi~1/s1)^2 + (xi~2/s2)^2)^1.5): each term
    c xi~1^p xi~2^q (c0 + rho^2)^e is at most |c| w sup_rho rho^(p+q) (c0 + rho^2)^e, with
    w = Q11^(-p/2) Q22^(-q/2) for a diagonal Q and lambda_min(Q)^(-(p+q)/2) otherwise, and the
    sum of those bounds the entry. Returns (bounds, coupled entries), or None where the form does not apply or a term's
    sup is infinite (undecided: the sum may still be bounded)."""
    coupled = [entry.subs(feature_substitution()) for entry in v_xi]
    state: dict[str, Any] = {"base": None}


    def radius_power(factor: sp.Expr) -> tuple[sp.Expr, sp.Expr] | None:
        """(scale, exponent) with factor = scale * B^exponent, B the one radius (normalised:
        its xi~1^2 coefficient 1), or None."""
        b, e = factor.as_base_exp()
        radial, k = _radial_base(b), 1
        if radial is None:                         # multiplied out: factor it back
            rb, k = sp.factor(b).as_base_exp()
            radial = _radial_base(rb) if k.is_Integer else None
        if radial is None:
            return None
        c0, a, b2, d = radial
        normal = (c0 / a, sp.Integer(1), b2 / a, d / a)
        if state["base"] is not None and normal != state["base"]:
            return None
        state["base"] = normal
        return a ** (e * k), e * k

    def split(product: sp.Expr) -> tuple[sp.Expr, int, int, sp.Expr] | None:
        """(const, p, q, radius exponent) of a product c xi~1^p xi~2^q B^e, or None."""
        const, p, q, ex = sp.Integer(1), 0, 0, sp.Integer(0)
        for factor in sp.Mul.make_args(product):
            b, e = factor.as_base_exp()
            if not factor.has(e1, e2):
                const *= factor
            elif b in (e1, e2) and e.is_Integer and e > 0:
                p, q = (p + int(e), q) if b == e1 else (p, q + int(e))
            else:
                power = radius_power(factor)
                if power is None:
                    return None
                const, ex = const * power[0], ex + power[1]
        return const, p, q, ex

    parsed = []
    for entry in coupled:
        # The numerator multiplied out into monomials; the denominator kept as factors (sympy
        # writes B^(3/2) as B*sqrt(B): multiplying it out would hide the radius).
        num, den = sp.fraction(sp.together(entry))
        below = split(den)
        if below is None or below[1] or below[2]:
            return None
        terms = []
        for term in sp.Add.make_args(sp.expand(num)):
            above = split(term)
            if above is None:
                return None
            terms.append((above[0] / below[0], above[1], above[2], above[3] - below[3]))
        parsed.append(terms)
    base = state["base"]
    if base is None:
        return None
    c0, a, b, d = base
    # rho^2 = xi~^T Q xi~ >= lambda_min(Q) |xi~|^2; without a cross term each axis apart.
    lam = (a + d) / 2 - sp.sqrt(((a - d) / 2) ** 2 + b ** 2 / 4)
    bounds = []
    for terms in parsed:
        total = sp.Integer(0)
        for const, p, q, ex in terms:
            sup = _sup_radial(p + q, c0, ex)
            if sup is None:
                return None
            weight = (a ** sp.Rational(-p, 2) * d ** sp.Rational(-q, 2) if b == 0
                      else lam ** sp.Rational(-(p + q), 2))
            total += sp.Abs(const) * weight * sup
        bounds.append(total)
    return bounds, sp.Matrix(coupled)


@check("kinematic.v_bounded")
def check_v_bounded(output: sp.Matrix | None = None, samples: int = 2000, seed: int = 0,
                    values: Mapping[str, Any] | None = None) -> Verdict:
    """Is v_xi in L_inf over all image features, with a bound? ``values``: {name: number} of
    the gains and the camera the bound is evaluated with (default the paper's)."""
    v_xi = passivity_output() if output is None else output
    bounds, method = output_bound(v_xi), "single-variable factors"
    if bounds is None:
        polar = polar_output_bound(v_xi)
        if polar is None:
            return symbolic("kinematic.v_bounded", "inconclusive",
                            "v_xi has a term that neither splits into single-variable factors "
                            "nor is polynomial times one elliptic radius of xi~ with a finite "
                            "sup")
        (bounds, v_xi), method = polar, "polar: one elliptic radius of xi~"
    if any(b.has(sp.oo, sp.zoo, sp.nan) for b in bounds):
        return symbolic("kinematic.v_bounded", "fail",
                        "v_xi is unbounded over the image features",
                        bound=sp.sstr(bounds), output=show(v_xi))
    # The bound must dominate |v_xi| at sampled points (a wrong bound would be caught here).
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(samples):
        point = sample_point(v_xi.free_symbols | set().union(*(b.free_symbols for b in bounds)),
                             PHYSICAL, rng)
        for entry, b in zip(v_xi, bounds):
            ratio = float(abs(evaluate(entry, point)) / evaluate(b, point))
            worst = max(worst, ratio)
            if ratio > 1 + 1e-12:
                return symbolic("kinematic.v_bounded", "error",
                                "derived bound violated at a sampled point (derivation bug)",
                                point=str(point))
    whose = "the paper's" if values is None else "the scenario's"
    values = numbers(set().union(*(b.free_symbols for b in bounds)),
                     {**PAPER_GAINS, **PAPER_NUMBERS} if values is None else values)
    paper_bound = [float(b.subs(values)) for b in bounds]
    return symbolic(
        "kinematic.v_bounded", "pass",
        f"v_xi is bounded for all features: |v_1| <= {paper_bound[0]:.3g}, "
        f"|v_2| <= {paper_bound[1]:.3g} with {whose} gains",
        bound=sp.sstr(bounds), paper_bound=str(paper_bound), method=method,
        sampled=f"max |v_i| / bound_i over {samples} seeded points: {worst:.3f}",
    )


@check("kinematic.closed_loop")
def check_kinematic_closed_loop(law: Callable[[sp.Matrix], sp.Matrix] | None = None,
                                Kc: sp.Matrix = paper.Kc_23) -> Verdict:
    """(24): with mu = mu_ref (23) and exact v_T, v^T (mu + J^-1 J_T v_T) = -v^T Kc v <= -lambda_min(Kc) |v|^2."""
    v_sym = sp.Matrix(sp.symbols("nu_1 nu_2", real=True))
    mu_ref = kinematic_law(v_sym, Kc) if law is None else law(v_sym)
    supply = sp.expand((v_sym.T * (mu_ref + feedforward_matrix() * v_T))[0, 0])
    printed = -(v_sym.T * Kc * v_sym)[0, 0]                            # (24) middle
    cmp = compare(supply, printed, domain=PHYSICAL.with_ranges(
        {v_sym[0]: (-1.0, 1.0), v_sym[1]: (-1.0, 1.0)}))
    if cmp.equal is not True:
        return from_comparison("kinematic.closed_loop",
                               "closed-loop supply -v^T Kc v of (24)", supply, printed, cmp)
    # -v^T Kc v <= -lambda_min(Kc) v^T v: for diagonal Kc, case by case on which entry is smaller.
    gap_ok = all(
        sp.simplify(((v_sym.T * Kc * v_sym)[0, 0] - lam * (v_sym.T * v_sym)[0, 0]).subs(case))
        .is_nonnegative is not False
        for lam, case in ((kc1, {kc2: kc1 + sp.Symbol("delta", nonnegative=True)}),
                          (kc2, {kc1: kc2 + sp.Symbol("delta", nonnegative=True)})))
    rate = closed_loop_error_rate(sp.Matrix(sp.symbols("nu_1 nu_2", real=True)), Kc)
    return symbolic("kinematic.closed_loop", "pass" if gap_ok else "fail",
                    "with mu = mu_ref and exact v_T the supply is -v^T Kc v <= -lambda_min(Kc)|v|^2: "
                    "the controller is strictly input passive",
                    compared=cmp.describe(),
                    error_dynamics="xi~_dot = J mu_ref + J_T v_T = " + show(rate)
                    + " with nu = v_xi: the v_T terms cancel")


@check("kinematic.v_zero_implies_error_zero")
def check_v_zero_implies_error_zero(K: sp.Matrix = paper.K_55,
                                    J: sp.Matrix | None = None) -> Verdict:
    """(27)-(28): v_xi = J^T K xi_tilde = 0 forces xi_tilde = 0 where J^T K is nonsingular."""
    J = image_jacobian() if J is None else J
    det = sp.factor(sp.simplify((J.T * K).det()))
    sign, info = sign_definite(det, PHYSICAL)
    if sign in ("positive", "negative"):
        return symbolic(
            "kinematic.v_zero_implies_error_zero", "conditional",
            "det(J^T K) never vanishes in view, so v_xi = 0 iff xi_tilde = 0; v_xi -> 0 gives "
            "xi_tilde -> 0 only while the target stays at bounded distance in view",
            det=sp.sstr(det),
            condition=("(27) => (28) needs a uniform lower bound on the smallest singular value "
                       "of J^T K along the trajectory: d_m >= d_min > 0 (bounded distance) and "
                       "bounded |x_m|, |xi_tilde| (target in the field of view); det -> 0 as "
                       "d_m -> 0. J itself is never singular on the domain (vision.J_invertible), "
                       "so the paper's 'singular position' is only the target receding to "
                       "infinity"))
    if sign in ("sign change", "zero"):
        return symbolic("kinematic.v_zero_implies_error_zero", "fail",
                        "det(J^T K) vanishes on the physical domain: v_xi = 0 does not force "
                        "xi_tilde = 0", det=sp.sstr(det), points=info)
    return symbolic("kinematic.v_zero_implies_error_zero", "inconclusive",
                    "could not decide the sign of det(J^T K)", det=sp.sstr(det))


#: This section's checks in report order (read by :mod:`.checks`).
KINEMATIC_CHECKS = (check_storage, check_passivity_identity, check_v_printed, check_v_bounded,
                    check_kinematic_closed_loop, check_v_zero_implies_error_zero)
