"""Turning a comparison into a symbolic Verdict, and the registry of symbolic checks."""

import sympy as sp

from pvs_verify.verdict import Verdict

__all__ = ["symbolic", "from_comparison", "show", "CHECKS", "check", "run_all"]

#: id -> check function, filled by the :func:`check` decorator in each section module.
CHECKS = {}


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


def symbolic(claim_id, paper_ref, status, summary, **detail):
    return Verdict(id=claim_id, paper_ref=paper_ref, kind="symbolic", status=status,
                   summary=summary, detail={k: v for k, v in detail.items() if v is not None})


def from_comparison(claim_id, paper_ref, what, derived, printed, comparison, **detail):
    """A pass/fail/inconclusive Verdict for "printed ``what`` equals the derived one"."""
    status = {True: "pass", False: "fail", None: "inconclusive"}[comparison.equal]
    if comparison.equal is True:
        summary = f"printed {what} matches the derivation"
    elif comparison.equal is False:
        summary = f"printed {what} differs from the derivation ({comparison.describe()})"
    else:
        summary = f"could not decide whether printed {what} matches the derivation"
    return symbolic(claim_id, paper_ref, status, summary, derived=show(derived),
                    printed=show(printed), compared=comparison.describe(), **detail)


def run_all(ids=None):
    """Run the registered symbolic checks (all of them, or those in ``ids``) in id order."""
    from . import dynamics, kinematic, robustness, vision  # noqa: F401  (registers the checks)

    wanted = list(CHECKS) if ids is None else list(ids)
    unknown = [i for i in wanted if i not in CHECKS]
    if unknown:
        raise ValueError(f"unknown check id(s): {', '.join(unknown)}")
    return [CHECKS[i]() for i in wanted]
