"""Testing the paper's inequalities along simulated trajectories (numeric verdicts).

Every integral (``closed_loop.INTEGRAL_NAMES``) is integrated with the state by the same
integrator, and evaluated at every time T of the output grid. V(0) is the line integral (19) along the straight
segment from 0 to xi_tilde(0) (the integral is path dependent for K of (55), see
``kinematic.storage``, so the path is part of the statement). The error bound of a margin is the
largest change of the margin curve when the run is repeated at 100x tighter tolerances, plus the
quadrature error of V(0); a margin inside its bound is ``inconclusive``.
"""

import functools
import math

import casadi as ca
import numpy as np
from scipy.integrate import quad

from . import native
from .closed_loop import structure
from .functions import functions, gain_vector, mapped
from .simulate import simulate, simulate_continuous
from .verdict import Verdict

__all__ = ["storage_at_start", "check_scenario", "SETTINGS", "CONVERGENCE_TOLERANCE",
           "lambda_min_M", "NUMERIC_IDS", "run_checks", "inequality_sides", "trajectory_sides"]

#: Numeric claim ids (the contract's, plus the corrected statements), in report order.
NUMERIC_IDS = ("ineq.22", "ineq.26", "ineq.43", "ineq.53", "ineq.53.corrected", "ineq.54",
               "ineq.54.corrected", "conv.error", "l2.gain")

#: conv.error: |xi_tilde_i(T_end)| must be below this [px].
CONVERGENCE_TOLERANCE = 1.0
TIGHTEN = 100.0
#: No error bound is below the double-precision resolution of the margin itself.
ROUNDING = 1e-13

#: The setting each inequality is stated in (Sections 4.2-4.6).
SETTINGS = {
    "kinematic": {"robot": {"dynamics": "ideal"}, "estimator": {"kind": "exact"}},
    "dynamic": {"robot": {"dynamics": "pioneer3dx"}, "estimator": {"kind": "exact"}},
    "estimated": {"robot": {"dynamics": "pioneer3dx"}, "estimator": {"kind": "alpha-beta"}},
}

ASSUMPTIONS = {
    "ineq.22": "(19) is a storage function with V_dot = xi~^T K xi~_dot; with K of (55) it is "
               "not (kinematic.storage): V depends on the path, so the supply integral is not "
               "bounded by the straight-segment V(0). Repair: K frozen at the goal features "
               "(--variant repaired), for which (19) is a storage function",
    "ineq.26": "follows from (22) and (24); fails with it",
    "ineq.43": "follows from (22) and (41); fails with (22)",
    "ineq.53": "(53) as printed needs eps >= 2 (robustness.eq53) and (22)",
    "ineq.54": "(54) as printed divides ||w||^2 but not V(0) by lambda_min(M) "
               "(robustness.eq54); with lambda_min(M) << 1 (lambda_M above) the V(0) term is "
               "far too small",
    "l2.gain": "(45) has no bias term; the derived bound carries 2 V(0)/(eps lambda_M)",
}


def assumption(claim_id, variant):
    """Which assumption of the proof breaks when ``claim_id`` fails for ``variant``."""
    if variant == "printed" and claim_id.split(".")[1] in ("22", "26", "43", "53"):
        return ("v_xi of (56) is not the passive output J^T K xi~ of the vision system "
                "(kinematic.v_printed), so the identity behind (22) does not hold and neither do "
                "the bounds built on it")
    return ASSUMPTIONS.get(claim_id.removesuffix(".corrected"), "")


def _gains(s):
    return gain_vector(s.controller)


@functools.cache
def _legendre(n):
    return np.polynomial.legendre.leggauss(n)


def storage_at_start(s, xi_tilde0):
    """V(0) = int_0^1 r xi~0^T K(xi_d + r xi~0) xi~0 dr (19) on the straight segment.

    Returns (value, absolute error estimate). The integrand is analytic on each piece between
    the break points (r = 0, 1, and where x_m changes sign, since |x_m| has a kink there), so
    Gauss-Legendre rules of 40 and 80 nodes per piece (pieces graded towards 0) give the value and
    the error estimate in vectorised evaluations; adaptive Gauss-Kronrod takes over if they
    disagree beyond 1e-13.
    """
    fn = functions()
    xi_d = np.asarray(s.controller.xi_d, dtype=float)
    e0 = np.asarray(xi_tilde0, dtype=float)
    gains = _gains(s)
    gain = fn.gain_matrix[s.controller.variant]
    # K11 has poles at r = +-i sqrt(c1)/|xi~0_1| (c1 + x_m^2), close to r = 0: grade the pieces
    # towards 0 so each is far from its poles relative to its length.
    breaks = {0.0, 1.0, 1 / 256, 1 / 64, 1 / 16, 1 / 4}
    if e0[0] != 0 and 0 < -xi_d[0] / e0[0] < 1:
        breaks.add(-xi_d[0] / e0[0])
    breaks = sorted(breaks)

    compiled = native.preferred()
    key = structure(s)

    def integrand(r):
        r = np.atleast_1d(r)
        xi = xi_d[:, None] + e0[:, None] * r[None, :]
        if compiled:                       # the same Function, compiled with the closed loop
            k = native.gain_diagonal(key, xi.T, xi_d, gains, compiled)
        else:
            k = np.asarray(mapped(gain, r.size, (1, 2))(xi, xi_d, gains)).reshape(2, -1).T
        return r * (k @ (e0 * e0))

    def gauss(*orders):
        """Composite Gauss-Legendre sums of every order, from one vectorised evaluation."""
        nodes, weights, owner = [], [], []
        for k, n in enumerate(orders):
            x, w = _legendre(n)
            for a, b in zip(breaks[:-1], breaks[1:]):
                nodes.append((b - a) / 2 * x + (a + b) / 2)
                weights.append((b - a) / 2 * w)
                owner.append(np.full(n, k))
        values = np.concatenate(weights) * integrand(np.concatenate(nodes))
        return np.bincount(np.concatenate(owner), values, minlength=len(orders))

    coarse, value = (float(v) for v in gauss(40, 80))
    # Floor: the rounding of summing a few hundred terms in double precision.
    err = max(abs(value - coarse), 64 * np.finfo(float).eps * abs(value))
    if err <= 1e-13 * abs(value):
        return value, err
    value, err = quad(lambda r: float(integrand(r)[0]), 0.0, 1.0, points=breaks[1:-1],
                      epsabs=0.0, epsrel=1e-13, limit=200)
    return value, err


def lambda_min_M(result):
    """lambda_min(M(t)), M = K^T J J^T K, on the output grid (``functions().lambda_min_M``,
    evaluated with the run's signals)."""
    return np.asarray(result.signals["lambda_M"], dtype=float).ravel()


def inequality_sides(result, V0, eps, ids=None):
    """(left side, right side) over the grid of every inequality (or of those in ``ids``), in
    the form lhs <= rhs."""
    q = result.extra["integrals"]
    lam = np.minimum.accumulate(lambda_min_M(result))
    ones = np.ones_like(q["supply"])
    forms = {
        "ineq.22": lambda: (-V0 * ones, q["supply"]),                           # (22), >= -V(0)
        "ineq.26": lambda: (q["v_sq"], V0 / eps * ones),                        # (26)
        # Integrals of squares are >= 0; interpolation may leave them at -1e-30 near 0.
        "ineq.43": lambda: (eps * q["v_sq"],
                            V0 + np.sqrt(np.maximum(q["v_sq"] * q["mu_tilde_sq"], 0))),
        "ineq.53": lambda: (q["v_sq"], q["w_sq"] / eps ** 2 + V0),              # (53)
        "ineq.53.corrected": lambda: (q["v_sq"], q["w_sq"] / eps ** 2 + 2 * V0 / eps),
        "ineq.54": lambda: (q["xi_tilde_sq"], q["w_sq"] / (lam * eps ** 2) + V0),   # (54)
        "ineq.54.corrected": lambda: (q["xi_tilde_sq"],
                                      (q["w_sq"] / eps ** 2 + 2 * V0 / eps) / lam),
    }
    return {k: form() for k, form in forms.items() if ids is None or k in ids}, lam


def _margins(result, V0, eps, ids=None):
    """Margin curves (rhs - lhs over the grid) of every inequality the run supports (or of
    those in ``ids``)."""
    sides, lam = inequality_sides(result, V0, eps, ids)
    return {k: rhs - lhs for k, (lhs, rhs) in sides.items()}, lam


def trajectory_sides(s, setting):
    """Simulate ``s`` in ``setting`` (a key of SETTINGS); returns (result, V(0), sides, lambda)."""
    sc = s.with_(**SETTINGS[setting])
    result = simulate(sc)
    V0, _ = storage_at_start(sc, result.signals["xi_tilde"][0])
    sides, lam = inequality_sides(result, V0, min(sc.controller.Kc))
    return result, V0, sides, lam


def _run_pair(s):
    """The run at its tolerances and at 100x tighter ones (geometry signals only)."""
    coarse = simulate_continuous(s, full=False)
    fine = simulate_continuous(s.with_(simulation={"rtol": s.simulation.rtol / TIGHTEN,
                                                   "atol": s.simulation.atol / TIGHTEN}),
                               full=False)
    return coarse, fine


REFS = {"ineq.22": "(22)", "ineq.26": "(26)", "ineq.43": "(43)", "ineq.53": "(53)",
        "ineq.53.corrected": "(53) corrected", "ineq.54": "(54)",
        "ineq.54.corrected": "(54) corrected", "conv.error": "(28), (44)", "l2.gain": "(45)"}
STATEMENTS = {
    "ineq.22": "int_0^T v_xi^T (mu + J^-1 J_T v_T) dt >= -V(0)",
    "ineq.26": "int_0^T ||v_xi||^2 dt <= V(0) / lambda_min(Kc)",
    "ineq.43": "eps ||v_xi||_2T^2 <= V(0) + ||v_xi||_2T ||mu~||_2T",
    "ineq.53": "||v_xi||_2T^2 <= ||w||_2T^2 / eps^2 + V(0)",
    "ineq.53.corrected": "||v_xi||_2T^2 <= ||w||_2T^2 / eps^2 + 2 V(0) / eps",
    "ineq.54": "||xi~||_2T^2 <= ||w||_2T^2 / (lambda_M eps^2) + V(0)",
    "ineq.54.corrected": "||xi~||_2T^2 <= (||w||_2T^2 / eps^2 + 2 V(0) / eps) / lambda_M",
}


def _verdict(claim_id, s, setting, coarse_curve, fine_curve, bound_extra, result, detail):
    """Verdict from the margin curve of the fine run; the bound is how much the minimum moved
    between the two tolerances, plus the propagated quadrature error of V(0)."""
    i = int(np.nanargmin(fine_curve))
    margin = float(fine_curve[i])
    bound = abs(margin - float(np.nanmin(coarse_curve))) + bound_extra
    bound = max(bound, ROUNDING * abs(margin))
    base = dict(statement=STATEMENTS.get(claim_id, ""), setting=setting,
                worst_time=f"{result.t[i]:.3f} s", run=f"status {result.status}: {result.message} "
                f"at t = {result.t[-1]:.2f} s", **detail)
    if result.status == -1:
        status, summary = "error", "integration failed; no verdict"
    elif margin < -bound:
        status = "fail"
        summary = f"violated at t = {result.t[i]:.2f} s by {-margin:.3e}"
        base["assumption"] = assumption(claim_id, s.controller.variant)
    elif margin <= bound:
        status, summary = "inconclusive", "margin inside the numerical error bound"
    elif not result.success:
        status = "inconclusive"
        summary = (f"holds up to t = {result.t[-1]:.2f} s, but the run stopped: "
                   f"{result.message}")
    else:
        status, summary = "pass", f"holds at every T of the grid, min margin at t = {result.t[i]:.2f} s"
    return Verdict(id=claim_id, paper_ref=REFS[claim_id], kind="numeric", status=status,
                   summary=summary, detail=base, scenario=s.name, variant=s.controller.variant,
                   margin=margin, error_bound=bound)


def check_scenario(s, ids=None):
    """Every numeric verdict for scenario ``s`` (its variant, gains and target), each in the
    setting its inequality is stated in (``SETTINGS``)."""
    eps = min(s.controller.Kc)
    out = []
    wanted = set(ids) if ids else None
    storage = {}                      # V(0) depends only on xi~(0) and K: shared by the settings

    def want(i):
        return wanted is None or i in wanted

    for setting, ineqs in (("kinematic", ("ineq.22", "ineq.26")),
                           ("dynamic", ("ineq.43", "conv.error")),
                           ("estimated", ("ineq.53", "ineq.53.corrected", "ineq.54",
                                          "ineq.54.corrected", "l2.gain"))):
        if not any(want(i) for i in ineqs):
            continue
        sc = s.with_(**SETTINGS[setting])
        coarse, fine = _run_pair(sc)
        e0 = tuple(fine.signals["xi_tilde"][0])
        if e0 not in storage:
            storage[e0] = storage_at_start(sc, e0)
        V0, V0_err = storage[e0]
        c_curves, _ = _margins(coarse, V0, eps, ineqs)
        f_curves, lam = _margins(fine, V0, eps, ineqs)
        j = int(np.argmin(lam))
        detail = {"V0": f"{V0:.6e} (straight segment, quadrature error {V0_err:.1e})",
                  "eps": f"lambda_min(Kc) = {eps:g}",
                  "lambda_M": f"inf lambda_min(M) = {lam[-1]:.3e} at t = {fine.t[j]:.2f} s",
                  "tolerances": f"rtol {sc.simulation.rtol:g}, atol {sc.simulation.atol:g}; "
                                f"bound from a rerun at {TIGHTEN:g}x tighter"}
        for claim_id in ineqs:
            if not want(claim_id):
                continue
            if claim_id == "conv.error":
                out.append(_convergence(sc, coarse, fine, detail))
            elif claim_id == "l2.gain":
                out.append(_l2_gain(sc, coarse, fine, V0, eps, lam, detail))
            else:
                coef = {"ineq.22": 1, "ineq.26": 1 / eps, "ineq.43": 1, "ineq.53": 1,
                        "ineq.53.corrected": 2 / eps, "ineq.54": 1,
                        "ineq.54.corrected": 2 / (eps * lam[-1])}[claim_id]
                out.append(_verdict(claim_id, sc, setting, c_curves[claim_id],
                                    f_curves[claim_id], coef * V0_err, fine, detail))
    return out


def _convergence(s, coarse, fine, detail):
    err = np.abs(fine.signals["xi_tilde"][-1]).max()
    err_c = np.abs(coarse.signals["xi_tilde"][-1]).max()
    margin = CONVERGENCE_TOLERANCE - err
    bound = max(abs(err - err_c), ROUNDING * abs(margin))
    d = dict(detail, statement=f"max_i |xi~_i(T_end)| <= {CONVERGENCE_TOLERANCE:g} px",
             final_error=f"{fine.signals['xi_tilde'][-1].round(4).tolist()} px at "
                         f"t = {fine.t[-1]:.2f} s", setting="dynamic",
             run=f"status {fine.status}: {fine.message}")
    if fine.status == -1:
        status, summary = "error", "integration failed"
    elif not fine.success:
        status, summary = "fail", f"no convergence: {fine.message} at t = {fine.t[-1]:.2f} s"
        d["assumption"] = "the target must stay in view (bounded d_m, x_m) for (27) => (28)"
    elif margin < -bound:
        status, summary = "fail", f"xi~ still {err:.3g} px at the end of the run"
        d["assumption"] = ("v_xi -> 0 is slow: K of (55) makes the bearing gain ~1/x_m^2 "
                           "small far from the goal")
    elif margin <= bound:
        status, summary = "inconclusive", "final error inside the numerical error bound"
    else:
        status, summary = "pass", f"final |xi~| = {err:.2e} px"
    return Verdict(id="conv.error", paper_ref=REFS["conv.error"], kind="numeric", status=status,
                   summary=summary, detail=d, scenario=s.name, variant=s.controller.variant,
                   margin=float(margin), error_bound=float(bound))


def _l2_gain(s, coarse, fine, V0, eps, lam, detail):
    from .linear import closed_loop_hinf_norm, velocity_dynamics_passive

    q_f, q_c = fine.extra["integrals"], coarse.extra["integrals"]
    gamma = 1 / (eps * math.sqrt(lam[-1]))

    def empirical(q):
        return math.sqrt(q["xi_tilde_sq"][-1] / q["w_sq"][-1]) if q["w_sq"][-1] > 0 else math.inf

    emp, emp_c = empirical(q_f), empirical(q_c)
    margin = gamma - emp
    bound = max(abs(emp - emp_c), ROUNDING * abs(margin)) if math.isfinite(emp) else math.inf
    hinf = closed_loop_hinf_norm(s)
    passive = velocity_dynamics_passive(s)
    d = dict(detail, statement="(45): ||xi~||_2T <= gamma ||w||_2T, gamma = 1/(eps sqrt(lambda_M))",
             gamma=f"{gamma:.4e}", empirical=f"||xi~||_2T / ||w||_2T = {emp:.4e} at T = "
                                             f"{fine.t[-1]:.2f} s",
             hinf=f"H-infinity norm of the kinematic loop linearised at the goal (w -> xi~): "
                  f"{hinf:.4e}",
             velocity_dynamics=f"linearised (29) at mu = 0, mu_r -> mu: passive = {passive}",
             setting="estimated", run=f"status {fine.status}: {fine.message}")
    if fine.status == -1:
        status, summary = "error", "integration failed"
    elif not math.isfinite(emp):
        status, summary = "inconclusive", "||w|| = 0 on the run: the gain is not exercised"
    elif margin < -bound:
        status, summary = "fail", f"empirical gain {emp:.3e} exceeds gamma = {gamma:.3e}"
        d["assumption"] = assumption("l2.gain", s.controller.variant)
    elif margin <= bound:
        status, summary = "inconclusive", "empirical gain within the error bound of gamma"
    elif not fine.success:
        status, summary = "inconclusive", f"holds, but the run stopped: {fine.message}"
    else:
        status, summary = "pass", f"empirical gain {emp:.3e} <= gamma = {gamma:.3e}"
    return Verdict(id="l2.gain", paper_ref=REFS["l2.gain"], kind="numeric", status=status,
                   summary=summary, detail=d, scenario=s.name, variant=s.controller.variant,
                   margin=float(margin), error_bound=float(bound))


def run_checks(scenarios, ids=None, progress=None):
    """Numeric verdicts for every scenario in turn; ``progress(i, n, label)`` before each."""
    out = []
    for i, sc in enumerate(scenarios):
        if progress:
            progress(i, len(scenarios), f"check {sc.name}/{sc.controller.variant}")
        out.extend(check_scenario(sc, ids))
    return out
