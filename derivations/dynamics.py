"""Sections 4.4-4.5: the velocity-based dynamic model (29) and the dynamic compensation (30)-(40).

The paper does not print H, C(mu), F(mu); they come from its reference [21] (Martins,
Sarcinelli-Filho, Carelli 2017) as ``docs/conventions.md`` gives them, together with the scalar model they must
reproduce and the two identified Pioneer 3-DX parameter sets.
"""

from collections.abc import Callable, Mapping, Sequence

import sympy as sp

from . import paper
from .equality import PHYSICAL, compare
from .symbols import kv, kw, lv, lw, mu, mu_t1, mu_t2, omega, th, v
from .paper_numbers import PAPER_COMPENSATION, PIONEER_MAX_SPEED, PIONEER_PARAMETERS
from .claims import check, from_comparison, show, symbolic
from .verdict import Verdict

__all__ = ["model_matrices", "compensation_law", "sector_gain"]

mu_tilde = sp.Matrix([mu_t1, mu_t2])
v_r, w_r = sp.symbols("v_r omega_r", real=True)
mu_r = sp.Matrix([v_r, w_r])


def model_matrices() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """H, C(mu), F(mu) read off the scalar model of [21] written as H mu_dot + C mu + F mu = mu_r.

    H is the input gain's inverse; C collects the terms skew in (v, omega); F the rest.
    """
    # Scalar model (docs/conventions.md): v_dot = th3/th1 w^2 - th4/th1 v + v_r/th1,
    #                          w_dot = -th5/th2 v w - th6/th2 w + w_r/th2.
    H = sp.diag(th[0], th[1])
    drift = -(H * paper.scalar_model_29).applyfunc(sp.expand)   # C mu + F mu
    # Split the quadratic terms th3 w^2 (in v's row) and th5 v w (in w's row): a skew C needs
    # C12 = -C21, so C = [[0, -th3 w], [th3 w, 0]] and the remainder of th5 v w goes into F22.
    C = sp.Matrix([[0, sp.diff(drift[0], omega, 2) / 2 * omega],
                   [-sp.diff(drift[0], omega, 2) / 2 * omega, 0]])
    rest = (drift - C * mu).applyfunc(sp.expand)
    F = sp.diag(sp.expand(rest[0] / v), sp.expand(rest[1] / omega))
    return H, C, F


def compensation_law(mu_ref: sp.Matrix, mu_ref_dot: sp.Matrix, H: sp.Matrix | None = None,
                     C: sp.Matrix | None = None, F: sp.Matrix | None = None,
                     T: sp.Matrix = paper.T_32) -> sp.Matrix:
    """(30): mu_r = H mu_ref_dot + C(mu) mu_ref + F(mu) mu_ref - T(mu_tilde)."""
    H, C, F = (model_matrices() if H is None else (H, C, F))
    return H * mu_ref_dot + C * mu_ref + F * mu_ref - T


def sector_gain(l_gain: sp.Expr, k_gain: sp.Expr, bound: sp.Expr | float) -> sp.Expr:
    """The largest kappa with x l tanh(k x / l) >= kappa x^2 on |x| <= bound."""
    return l_gain * sp.tanh(k_gain * bound / l_gain) / bound


# --------------------------------------------------------------------------- checks

@check("dynamics.model")
def check_dynamic_model(H: sp.Matrix = paper.H_29, C: sp.Matrix = paper.C_29,
                        F: sp.Matrix = paper.F_29) -> Verdict:
    """(29): H mu_dot + C mu + F mu = mu_r against the scalar model equations of [21]."""
    mu_dot = H.inv() * (mu_r - C * mu - F * mu)
    scalar = paper.scalar_model_29 + sp.Matrix([v_r / th[0], w_r / th[1]])
    derived = model_matrices()
    domain = PHYSICAL.with_ranges({v_r: (-1.0, 1.0), w_r: (-1.0, 1.0)})
    return from_comparison("dynamics.model", "H, C(mu), F(mu)", scalar, mu_dot,
                           compare(scalar, mu_dot, domain=domain),
                           derived_matrices=show(sp.Matrix.hstack(*derived)))


@check("dynamics.C_skew")
def check_C_skew(C: sp.Matrix = paper.C_29) -> Verdict:
    residual = (C + C.T).applyfunc(sp.simplify)
    cmp = compare(residual, sp.zeros(2, 2))
    return from_comparison("dynamics.C_skew", "C(mu) + C(mu)^T = 0", residual,
                           sp.zeros(2, 2), cmp)


@check("dynamics.F_pd")
def check_F_pd(F: sp.Matrix = paper.F_29,
               parameters: Mapping[str, Sequence[float]] = PIONEER_PARAMETERS,
               max_speed: float = PIONEER_MAX_SPEED) -> Verdict:
    """F(mu) symmetric positive definite: on which speeds, for both Pioneer parameter sets."""
    sym = (F - F.T).applyfunc(sp.simplify)
    if sym != sp.zeros(2, 2):
        return symbolic("dynamics.F_pd", "fail", "F(mu) is not symmetric",
                        F=show(F), asymmetry=show(sym))
    minors = [sp.expand(F[0, 0]), sp.expand(F.det())]
    rows, ok = [], True
    for name, values in parameters.items():
        subs = dict(zip(th, values))
        conds = [sp.solve_univariate_inequality(m.subs(subs) > 0, v, relational=False)
                 for m in minors]
        region = sp.Intersection(*conds)
        inside = sp.Interval(-max_speed, max_speed).is_subset(region)
        ok &= bool(inside)
        lam = min(float(sp.Min(*[F[i, i].subs(subs).subs(v, s) for i in range(2)]))
                  for s in (-max_speed, max_speed))
        rows.append(f"{name}: F > 0 for v in {region}; |v| <= {max_speed} m/s "
                    f"{'inside' if inside else 'NOT inside'}; lambda_min(F) >= {lam:.4f} there")
    condition = (f"F > 0 iff {sp.sstr(minors[0])} > 0 and {sp.sstr(minors[1])} > 0, a condition "
                 "on the speed v")
    if not ok:
        return symbolic("dynamics.F_pd", "fail",
                        "F(mu) loses positive definiteness within the robot's speed range",
                        condition=condition, parameter_sets="; ".join(rows))
    return symbolic("dynamics.F_pd", "conditional",
                    f"F(mu) > 0 only on a range of v; both Pioneer sets satisfy it for |v| <= "
                    f"{max_speed} m/s", condition=condition, parameter_sets="; ".join(rows))


@check("dynamics.closed_loop")
def check_dynamic_closed_loop(
        law: Callable[[sp.Matrix, sp.Matrix], sp.Matrix] = compensation_law,
        closed_loop: Callable[[sp.Matrix], sp.Matrix] = paper.closed_loop_33) -> Verdict:
    """(29) with (30) gives (33): H mu~_dot + C mu~ + F mu~ = -T(mu~)."""
    mu_ref = sp.Matrix(sp.symbols("v_ref omega_ref", real=True))
    mu_ref_dot = sp.Matrix(sp.symbols("vdot_ref omegadot_ref", real=True))
    H, C, F = model_matrices()
    mu_dot = H.inv() * (law(mu_ref, mu_ref_dot) - C * mu - F * mu)          # (29) with (30)
    derived = (H * (mu_dot - mu_ref_dot)).subs({mu_t1: v - mu_ref[0], mu_t2: omega - mu_ref[1]})
    printed = closed_loop(mu_tilde).subs({mu_t1: v - mu_ref[0], mu_t2: omega - mu_ref[1]})
    domain = PHYSICAL.with_ranges({s: (-1.0, 1.0) for s in (*mu_ref, *mu_ref_dot)})
    return from_comparison("dynamics.closed_loop", "closed loop (33)",
                           derived.applyfunc(sp.expand), printed.applyfunc(sp.expand),
                           compare(derived, printed, domain=domain),
                           note="(30) prints H r_dot_ref^c: read as H mu_dot_ref^c, the only "
                                "reading with matching dimensions")


@check("dynamics.Vdot")
def check_Vdot(printed: sp.Expr | None = None) -> Verdict:
    """(34)-(35): V = mu~^T H mu~ / 2 along (33); V_dot < 0 needs F > 0 and mu~^T T > 0."""
    H, C, F = model_matrices()
    mu_tilde_dot = H.inv() * paper.closed_loop_33(mu_tilde)                 # (33)
    derived = sp.expand((mu_tilde.T * H * mu_tilde_dot)[0, 0])             # d/dt (34), H const
    printed = paper.Vdot_35(mu_tilde) if printed is None else printed
    cmp = compare(derived, sp.expand(printed))
    if cmp.equal is not True:
        return from_comparison("dynamics.Vdot", "V_dot (35)", derived, printed, cmp)
    skew_term = sp.expand((mu_tilde.T * C * mu_tilde)[0, 0])
    return symbolic("dynamics.Vdot", "conditional",
                    "(35) holds, the C term vanishes; V_dot < 0 for mu~ != 0 needs F(mu) > 0 "
                    "(a speed condition, see dynamics.F_pd)",
                    compared=cmp.describe(), skew_term=f"mu~^T C mu~ = {sp.sstr(skew_term)}",
                    tanh_term=("mu~_i l_i tanh(k_i mu~_i / l_i) > 0 for mu~_i != 0, k_i > 0 and "
                               "either sign of l_i (the product is even in l_i)"),
                    condition="F(mu) > 0 along the trajectory")


@check("dynamics.T_sector")
def check_T_sector(T: sp.Matrix = paper.T_32,
                   compensation: Mapping[str, float] = PAPER_COMPENSATION) -> Verdict:
    """mu~^T T(mu~) >= lambda_min(K_T) mu~^T mu~: on what domain, with what K_T."""
    x = sp.Symbol("x", real=True)
    X = sp.Symbol("X", positive=True)
    rows, statuses = [], []
    for i, (l_gain, k_gain, l_name, k_name) in enumerate(((lv, kv, "l_v", "k_v"),
                                                          (lw, kw, "l_omega", "k_omega"))):
        ratio = sp.simplify(T[i].subs(mu_tilde[i], x) * x / x ** 2)          # mu~_i T_i / mu~_i^2
        numbers = {l_gain: compensation[l_name], k_gain: compensation[k_name]}
        at_zero = sp.limit(ratio.subs(numbers), x, 0)
        at_inf = sp.limit(ratio.subs(numbers), x, sp.oo)
        if not (at_zero.is_positive and at_inf.is_nonnegative):
            statuses.append("fail")
            rows.append(f"component {i}: mu~ T / mu~^2 -> {at_zero} at 0, {at_inf} at infinity")
            continue
        decreasing = sp.diff(ratio.subs(x, X), X).subs(numbers)
        statuses.append("ok" if at_inf == 0 else "global")
        examples = ", ".join(
            f"|mu~| <= {b}: {float(sector_gain(l_gain, k_gain, b).subs(numbers)):.4g}"
            for b in (0.1, 0.5, 1.0))
        rows.append(f"component {i}: mu~ T / mu~^2 = {sp.sstr(ratio)}, from {at_zero} at 0 "
                    f"down to {at_inf} as |mu~| -> oo with the paper's gains (decreasing: d/dX < 0 at X = 1: "
                    f"{float(decreasing.subs(X, 1)) < 0}); kappa on |mu~| <= X is "
                    f"{sp.sstr(sector_gain(l_gain, k_gain, X))}; paper gains: {examples}")
    if "fail" in statuses:
        return symbolic("dynamics.T_sector", "fail",
                        "T(mu~) does not lie in a sector [kappa, .] with kappa > 0 near 0",
                        components="; ".join(rows))
    if all(s == "global" for s in statuses):
        return symbolic("dynamics.T_sector", "pass",
                        "a constant K_T > 0 exists on the whole velocity-error space",
                        components="; ".join(rows))
    return symbolic(
        "dynamics.T_sector", "conditional",
        "K_T > 0 exists only on a bounded domain |mu~_i| <= X_i (tanh saturates): "
        "K_T = diag(l_i tanh(k_i X_i / l_i) / X_i)",
        components="; ".join(rows),
        condition=("mu~ stays in a bounded set, which (36) mu~ in L_inf supplies: take X_i from "
                   "the bound on V(0); globally only K_T = 0, and then (39)-(40) still hold "
                   "with lambda_min(F) alone"))


#: This section's checks in report order (read by :mod:`.checks`).
DYNAMICS_CHECKS = (check_dynamic_model, check_C_skew, check_F_pd, check_dynamic_closed_loop,
                   check_Vdot, check_T_sector)
