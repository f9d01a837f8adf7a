"""Turning a comparison into a symbolic Verdict, and the registry of symbolic checks."""

import sympy as sp

from pvs_verify.verdict import Verdict

__all__ = ["symbolic", "from_comparison", "show", "CHECKS", "CLAIM_IDS", "check", "registered",
           "run_all"]

#: id -> check function, filled by the :func:`check` decorator in each section module.
CHECKS = {}

#: The symbolic claim ids (contract: never renamed), in report order.
CLAIM_IDS = (
    "vision.features", "vision.J1", "vision.J2", "vision.A", "vision.J0", "vision.JT", "vision.J",
    "vision.model", "vision.J_invertible", "vision.Jinv_JT",
    "kinematic.storage", "kinematic.passivity_identity", "kinematic.v_printed",
    "kinematic.v_bounded", "kinematic.closed_loop", "kinematic.v_zero_implies_error_zero",
    "dynamics.model", "dynamics.C_skew", "dynamics.F_pd", "dynamics.closed_loop", "dynamics.Vdot",
    "dynamics.T_sector",
    "robustness.eq53", "robustness.eq54", "robustness.gamma",
)


#: The paper's equations behind each symbolic claim: the one place its reference is written.
PAPER_REFS = {
    "vision.features": "(3)-(6)",
    "vision.J1": "(7)-(8)",
    "vision.J2": "(9)",
    "vision.A": "(10)",
    "vision.J0": "(11)",
    "vision.JT": "(13), (15)",
    "vision.J": "(12), (16)",
    "vision.model": "(14)",
    "vision.J_invertible": "(16), (23)",
    "vision.Jinv_JT": "(23)",
    "kinematic.storage": "(19), (55)",
    "kinematic.passivity_identity": "(20)-(22)",
    "kinematic.v_printed": "(21), (55), (56)",
    "kinematic.v_bounded": "(21), (55), Section 4.2",
    "kinematic.closed_loop": "(23)-(25)",
    "kinematic.v_zero_implies_error_zero": "(27)-(28)",
    "dynamics.model": "(29), [21]",
    "dynamics.C_skew": "(29), (35)",
    "dynamics.F_pd": "(29), (35), (37)",
    "dynamics.closed_loop": "(30)-(33)",
    "dynamics.Vdot": "(34)-(35)",
    "dynamics.T_sector": "(32), (37)-(38)",
    "robustness.eq53": "(49)-(53)",
    "robustness.eq54": "(53)-(54)",
    "robustness.gamma": "(45), (54)",
}


def check(claim_id):
    """Register a symbolic check under its contract id."""
    def register(fn):
        if claim_id in CHECKS:
            raise ValueError(f"duplicate check id {claim_id}")
        CHECKS[claim_id] = fn
        fn.claim_id = claim_id
        return fn
    return register


def show(expr):
    """A compact, stable text form of an expression or matrix for a Verdict's detail."""
    if isinstance(expr, sp.MatrixBase):
        return sp.sstr(expr.tolist())
    return sp.sstr(expr)


def symbolic(claim_id, status, summary, **detail):
    """A symbolic Verdict; its paper reference is the claim's entry of :data:`PAPER_REFS`."""
    return Verdict(id=claim_id, paper_ref=PAPER_REFS[claim_id], kind="symbolic", status=status,
                   summary=summary, detail={k: v for k, v in detail.items() if v is not None})


def from_comparison(claim_id, what, derived, printed, comparison, **detail):
    """A pass/fail/inconclusive Verdict for "printed ``what`` equals the derived one"."""
    status = {True: "pass", False: "fail", None: "inconclusive"}[comparison.equal]
    if comparison.equal is True:
        summary = f"printed {what} matches the derivation"
    elif comparison.equal is False:
        where = (f" in entry {comparison.entry} (row, column from 0)"
                 if comparison.entry is not None else "")
        summary = f"printed {what} differs from the derivation{where}"
    else:
        summary = f"could not decide whether printed {what} matches the derivation"
    return symbolic(claim_id, status, summary, derived=show(derived),
                    printed=show(printed), compared=comparison.describe(), **detail)


def registered():
    """Import the section modules (which registers their checks) and return the registry."""
    from . import dynamics, kinematic, robustness, vision  # noqa: F401

    return CHECKS


def run_all(ids=None, progress=None):
    """Run the symbolic checks (all of them, or those in ``ids``) in report order.

    ``progress(i, n, claim_id)`` is called before each check, if given.
    """
    checks = registered()
    wanted = [i for i in CLAIM_IDS if i in checks] if ids is None else list(ids)
    unknown = [i for i in wanted if i not in checks]
    if unknown:
        raise ValueError(f"unknown check id(s): {', '.join(unknown)}")
    out = []
    for n, claim_id in enumerate(wanted):
        if progress:
            progress(n, len(wanted), claim_id)
        out.append(_run_one(claim_id, checks[claim_id]))
    return out


def _run_one(claim_id, check_fn):
    """The check's Verdict; a check that raises is an ``error`` verdict naming the exception
    (the claim could not be decided), never a crash of the whole run."""
    try:
        return check_fn()
    except Exception as exc:    # noqa: BLE001 - any failure inside sympy is reported, not raised
        first = (str(exc).splitlines() or [""])[0]
        return symbolic(claim_id, "error", f"the check raised {type(exc).__name__}; no verdict",
                        reason=f"{type(exc).__name__}: {first}")
