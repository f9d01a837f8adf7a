"""The helpers every symbolic check uses (a leaf module: it imports no section).

:func:`check` tags a check function with its contract id; :func:`symbolic` and
:func:`from_comparison` turn a result into a Verdict whose paper reference is looked up in
:data:`PAPER_REFS`. The runner that lists the checks is :mod:`.checks`, above the sections.
"""

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ParamSpec, Protocol, cast

import sympy as sp

from .verdict import Verdict

if TYPE_CHECKING:
    from .equality import Comparison

_P = ParamSpec("_P")


class Check(Protocol[_P]):
    """A symbolic check as :func:`check` tags it: a function returning a Verdict, with the
    contract id of its claim as ``claim_id``."""

    claim_id: str
    __name__: str
    __qualname__: str

    def __call__(self, *args: _P.args, **kwargs: _P.kwargs) -> Verdict: ...

__all__ = ["symbolic", "from_comparison", "show", "check", "Check", "PAPER_REFS"]

#: The symbolic claim ids (contract: never renamed) in report order, with the paper's equations
#: behind each: the one place a claim's reference is written.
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


def check(claim_id: str) -> Callable[[Callable[_P, Verdict]], Check[_P]]:
    """Tag a symbolic check with its contract id (``fn.claim_id``); the section module lists
    its checks in its tuple of checks (``VISION_CHECKS`` of :mod:`.vision`...), which :mod:`.checks` reads."""
    if claim_id not in PAPER_REFS:
        raise ValueError(f"check id {claim_id!r} has no entry in PAPER_REFS")

    def tag(fn: Callable[_P, Verdict]) -> Check[_P]:
        tagged = cast("Check[_P]", fn)
        tagged.claim_id = claim_id
        return tagged

    return tag


def show(expr: Any) -> str:
    """A compact, stable text form of an expression or matrix for a Verdict's detail."""
    if isinstance(expr, sp.MatrixBase):
        return sp.sstr(expr.tolist())
    return sp.sstr(expr)


def symbolic(claim_id: str, status: str, summary: str, **detail: Any) -> Verdict:
    """A symbolic Verdict; its paper reference is the claim's entry of :data:`PAPER_REFS`."""
    return Verdict(id=claim_id, paper_ref=PAPER_REFS[claim_id], kind="symbolic", status=status,
                   summary=summary, detail={k: v for k, v in detail.items() if v is not None})


def from_comparison(claim_id: str, what: str, derived: Any, printed: Any,
                    comparison: "Comparison", **detail: Any) -> Verdict:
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
