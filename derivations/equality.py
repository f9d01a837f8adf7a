"""Symbolic equality of a derived and a printed expression.

Exact canonical form of ``a - b`` first; where that does not reduce to zero, seeded random
evaluation at high precision on the physical domain decides. ``Expr.equals`` may answer ``None``:
that is "unknown", never "equal", so it is not used as a verdict.
"""

import functools
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import mpmath
import numpy as np
import sympy as sp

from . import symbols as S

__all__ = ["Domain", "Comparison", "compare", "PHYSICAL", "sample_point", "evaluate",
           "quadratic_form", "positive_definite", "sign_definite"]

#: Working precision of the random evaluation [decimal digits] and the relative residual above
#: which two entries are declared different. Round-off at 50 digits is ~1e-45 relative.
DPS = 50
REL_TOL = mpmath.mpf("1e-30")


@dataclass(frozen=True)
class Domain:
    """Box of symbol ranges ``{symbol: (lo, hi)}`` plus an optional constraint on a point."""

    ranges: dict[Any, tuple[float, float]]
    constraint: Callable[[dict[Any, Any]], bool] | None = None

    def with_ranges(self, updates: Mapping[Any, tuple[float, float]]) -> "Domain":
        """A copy with the ranges ``{symbol: (lo, hi)}`` added or replaced."""
        return Domain({**self.ranges, **updates}, self.constraint)

    def with_constraint(self, constraint: Callable[[dict[Any, Any]], bool] | None) -> "Domain":
        return Domain(dict(self.ranges), constraint)


# The physical domain: f, D, d > 0, |phi| < pi/2, gains > 0; image quantities in pixels.
PHYSICAL = Domain({
    S.f: (200.0, 2000.0), S.D: (0.05, 0.6), S.d: (0.3, 8.0), S.phi: (-1.3, 1.3),
    S.x_m: (-900.0, 900.0), S.d_m: (5.0, 900.0),
    S.e1: (-600.0, 600.0), S.e2: (-400.0, 400.0), S.xd1: (-300.0, 300.0), S.xd2: (20.0, 500.0),
    S.k1: (0.05, 40.0), S.k2: (0.05, 40.0), S.a1: (0.5, 200.0), S.a2: (0.5, 200.0),
    S.b1: (0.5, 100.0), S.b2: (0.5, 100.0), S.c1: (0.5, 100.0), S.c2: (0.5, 100.0),
    S.kc1: (0.1, 100.0), S.kc2: (0.1, 100.0),
    S.v: (-1.5, 1.5), S.omega: (-2.0, 2.0), S.vTx: (-1.5, 1.5), S.vTz: (-1.5, 1.5),
    S.th[0]: (0.1, 1.0), S.th[1]: (0.1, 1.0), S.th[2]: (-0.1, 0.1), S.th[3]: (0.5, 1.5),
    S.th[4]: (-0.1, 0.1), S.th[5]: (0.5, 1.5),
    S.lv: (0.005, 1.0), S.lw: (0.005, 1.0), S.kv: (0.01, 1.0), S.kw: (0.01, 1.0),
    S.mu_t1: (-1.0, 1.0), S.mu_t2: (-1.0, 1.0),
})


@dataclass
class Comparison:
    """Outcome of :func:`compare`. ``equal`` is True, False, or None (could not decide)."""

    equal: bool | None
    method: str
    entry: tuple[int, ...] | None = None
    point: dict[str, Any] | None = None
    derived_value: object = None
    printed_value: object = None
    residual: object = None
    max_residual: float = 0.0
    points: int = 0
    notes: list[str] = field(default_factory=list)

    def describe(self) -> str:
        """One line: how equality was decided, or where the two differ."""
        if self.equal is True:
            if self.method == "exact":
                return "equal: a - b simplifies to 0"
            return (f"equal by evaluation at {self.points} seeded points ({DPS} digits), "
                    f"max relative residual {self.max_residual:.1e}")
        if self.equal is False:
            where = f"entry {self.entry}" if self.entry is not None else "expression"
            if self.method == "shape":
                return f"shapes differ: {self.notes[0]}"
            pt = ", ".join(f"{k}={_fmt(v)}" for k, v in (self.point or {}).items())
            return (f"{where} differs at {pt}: derived {_fmt(self.derived_value)}, "
                    f"printed {_fmt(self.printed_value)}")
        return f"undecided: {'; '.join(self.notes)}"


def _fmt(x):
    if x is None:
        return "?"
    try:
        return f"{float(mpmath.re(x)):.6g}"
    except (TypeError, ValueError):
        return str(x)


def sample_point(free: Iterable[sp.Symbol], domain: Domain, rng: np.random.Generator,
                 max_tries: int = 10_000) -> dict[sp.Symbol, mpmath.mpf]:
    """A seeded random point of ``domain`` for the symbols ``free`` (as ``{symbol: mpf}``)."""
    missing = [s for s in free if s not in domain.ranges]
    if missing:
        raise ValueError(f"no domain range for symbol(s) {', '.join(map(str, missing))}")
    for _ in range(max_tries):
        point = {s: mpmath.mpf(rng.uniform(*domain.ranges[s])) for s in sorted(free, key=str)}
        if domain.constraint is None or domain.constraint(point):
            return point
    raise ValueError("domain constraint rejected every sampled point")


@functools.lru_cache(maxsize=512)
def _compiled(expr, syms):
    return sp.lambdify(syms, expr, modules="mpmath")


def evaluate(expr: Any, point: Mapping[sp.Symbol, Any]) -> Any:
    """Evaluate ``expr`` at ``point`` with :data:`DPS` digits (mpmath)."""
    syms = tuple(sorted(point, key=str))
    with mpmath.workdps(DPS):
        return _compiled(sp.sympify(expr), syms)(*[point[s] for s in syms])


def _as_matrix(x):
    return x if isinstance(x, sp.MatrixBase) else sp.Matrix([[x]])


def _exact_zero(diff):
    diff = sp.sympify(diff)
    if diff == 0:
        return True
    return sp.simplify(diff) == 0


def compare(derived: Any, printed: Any, *, domain: Domain = PHYSICAL, n: int = 24,
            seed: int = 0, exact: bool = True) -> Comparison:
    """Decide whether ``derived`` and ``printed`` (expressions or matrices) are equal.

    Parameters
    ----------
    derived, printed : sympy.Expr or sympy.Matrix
    domain : Domain
        Where the random evaluation samples; every free symbol must have a range.
    n : int
        Number of seeded evaluation points per entry.
    seed : int
        Seed of ``numpy.random.default_rng``.
    exact : bool
        Try the exact canonical form first (skip it for expressions known to be heavy).
    """
    a, b = _as_matrix(sp.sympify(derived)), _as_matrix(sp.sympify(printed))
    if a.shape != b.shape:
        return Comparison(False, "shape", notes=[f"derived {a.shape}, printed {b.shape}"])
    rng = np.random.default_rng(seed)
    undecided_entries = []
    for idx in np.ndindex(*a.shape):
        diff = a[idx] - b[idx]
        if exact and _exact_zero(diff):
            continue
        undecided_entries.append(idx)
    if not undecided_entries:
        return Comparison(True, "exact")
    max_res = mpmath.mpf(0)
    for idx in undecided_entries:
        free = (a[idx].free_symbols | b[idx].free_symbols)
        for _ in range(n):
            point = sample_point(free, domain, rng)
            with mpmath.workdps(DPS):
                va, vb = evaluate(a[idx], point), evaluate(b[idx], point)
                scale = max(abs(va), abs(vb), mpmath.mpf("1e-40"))
                res = abs(va - vb) / scale
            if res > REL_TOL:
                return Comparison(False, "evaluation", entry=tuple(int(i) for i in idx),
                                  point={str(k): v for k, v in point.items()},
                                  derived_value=va, printed_value=vb, residual=res,
                                  points=n)
            max_res = max(max_res, res)
    return Comparison(True, "evaluation", max_residual=float(max_res), points=n)


def _positive_quadratic(base):
    """Whether ``base`` = c + x^T Q x in its two real symbols of unknown sign is proved > 0:
    no linear terms, c > 0 and Q positive definite (Q11 > 0 and det Q > 0), each by the
    symbols' assumptions."""
    real = sorted((s for s in base.free_symbols if s.is_real and not s.is_positive), key=str)
    form = quadratic_form(base, *real) if len(real) == 2 else None
    if form is None:
        return False
    c, a, b, d = form
    return bool(c.is_positive and positive_definite(a, b, d))


def positive_definite(a: sp.Expr, b: sp.Expr, d: sp.Expr) -> bool:
    """Whether a x^2 + b x y + d y^2 is proved positive definite (a > 0 and 4ad - b^2 > 0, by
    the symbols' assumptions)."""
    return bool(a.is_positive and (4 * a * d - b ** 2).is_positive)


def quadratic_form(expr: sp.Expr, x: sp.Symbol,
                   y: sp.Symbol) -> tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr] | None:
    """(c, a, b, d) where ``expr`` = c + a x^2 + b x y + d y^2 (coefficients free of x, y),
    else None."""
    try:
        poly = sp.Poly(sp.expand(expr), x, y)
    except sp.PolynomialError:
        return None
    terms = dict(poly.terms())
    if not set(terms) <= {(0, 0), (2, 0), (1, 1), (0, 2)}:
        return None
    return tuple(sp.sympify(terms.get(k, 0)) for k in ((0, 0), (2, 0), (1, 1), (0, 2)))


def _positive_by_factors(expr, refactor=True):
    """Whether every factor of ``expr`` is proved positive: by the symbols' assumptions, or as a
    real power of c + a positive definite quadratic form in two real symbols (a base that is a
    product of such powers multiplied out is factored back once)."""
    for factor in sp.Mul.make_args(sp.factor_terms(expr)):
        if factor.is_positive:
            continue
        base, exponent = factor.as_base_exp()
        if not exponent.is_real:
            return False
        if _positive_quadratic(base):
            continue
        if not (refactor and _positive_by_factors(sp.factor(base), refactor=False)):
            return False
    return True


def sign_definite(expr: Any, domain: Domain = PHYSICAL, samples: int = 4000,
                  seed: int = 0) -> tuple[str, str]:
    """The sign of ``expr`` on ``domain``: ("positive" | "negative", proof) from the symbols'
    assumptions or its factors; ("zero", point), ("not real", point) or ("sign change",
    points) from seeded sampling; or ("unknown", note)."""
    expr = sp.sympify(expr)
    if expr == 0:
        return "zero", "identically zero"
    if expr.is_positive:
        return "positive", "by the symbols' assumptions"
    if expr.is_negative:
        return "negative", "by the symbols' assumptions"
    if _positive_by_factors(expr):
        return "positive", ("by the factors: each positive by the symbols' assumptions or a "
                            "power of c + a positive definite quadratic form")
    rng = np.random.default_rng(seed)
    seen: dict[str, dict[sp.Symbol, mpmath.mpf]] = {}
    for _ in range(samples):
        point = sample_point(expr.free_symbols, domain, rng)
        value = evaluate(expr, point)
        if getattr(value, "imag", 0) != 0:       # e.g. a negative base to a fractional power
            return "not real", ", ".join(f"{s}={float(x):.6g}" for s, x in point.items())
        value = getattr(value, "real", value)
        if value == 0:
            return "zero", ", ".join(f"{s}={float(x):.6g}" for s, x in point.items())
        key = "positive" if value > 0 else "negative"
        seen.setdefault(key, point)
        if len(seen) == 2:
            pts = "; ".join(
                f"{k} at " + ", ".join(f"{s}={float(x):.6g}" for s, x in p.items())
                for k, p in seen.items())
            return "sign change", pts
    return "unknown", f"no sign change at {samples} seeded points, not proved"
