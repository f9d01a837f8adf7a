"""An exact bound on the commands mu_r of the compensation (30)-(32) over a box, by interval
arithmetic in rational numbers.

(30) is derived in :mod:`.dynamics` (``compensation_law``, H, C(mu), F(mu) of the model (29));
here it is evaluated over intervals: the measured speed mu = (v, omega), the reference it
tracks mu_f = (v_f, omega_f), its rate mu_f_dot, and the tanh of (32), which lies in [-1, 1]
whatever its argument. Every number is a sympy Rational (a float enters as its exact binary
value), so each step of the interval arithmetic is exact and the bound is sound, with no
rounding; each symbol enters (30) once per term, so the bound is the supremum of the
polynomial part over the box, plus |l_v| (|l_omega|) for the tanh term.

Also the box of speeds the Pioneer 3-DX can reach under commands so bounded
(:func:`reachable_speeds`): the model (29) keeps |v| <= V and |omega| <= W once the bound of
the commands on that box pushes every face of it inward.
"""

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import sympy as sp

from . import paper
from .dynamics import compensation_law, model_matrices
from .symbols import kv, kw, lv, lw, omega, th, v

__all__ = ["Interval", "interval_of", "CommandBound", "command_bound", "reachable_speeds"]

_V_F, _W_F, _VD_F, _WD_F = sp.symbols("v_f omega_f vdot_f omegadot_f", real=True)


class Interval(NamedTuple):
    """The closed interval [low, high] of rationals."""

    low: sp.Rational
    high: sp.Rational

    @property
    def magnitude(self) -> sp.Rational:
        """max |x| over the interval."""
        return max(abs(self.low), abs(self.high))


def _exact(x: float) -> sp.Rational:
    return sp.Rational(x)             # a float's exact binary value


def _times(a: Interval, b: Interval) -> Interval:
    products = [a.low * b.low, a.low * b.high, a.high * b.low, a.high * b.high]
    return Interval(min(products), max(products))


def interval_of(expr: sp.Expr, box: Mapping[sp.Symbol, Interval]) -> Interval:
    """An enclosure of ``expr`` over ``box`` by exact interval arithmetic: sums, products,
    integer powers, numbers, the symbols of ``box``, and tanh (in [-1, 1]).

    Raises
    ------
    ValueError
        For a symbol outside the box or an operation it does not enclose.
    """
    if expr.is_Number:
        q = sp.Rational(expr)
        return Interval(q, q)
    if expr.is_Symbol:
        if expr not in box:
            raise ValueError(f"no interval for {expr}")
        return box[expr]
    if expr.is_Add:
        parts = [interval_of(a, box) for a in expr.args]
        return Interval(sum((p.low for p in parts), sp.Integer(0)),
                        sum((p.high for p in parts), sp.Integer(0)))
    if expr.is_Mul:
        out = Interval(sp.Integer(1), sp.Integer(1))
        for a in expr.args:
            out = _times(out, interval_of(a, box))
        return out
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
        base = interval_of(expr.base, box)
        n = int(expr.exp)
        ends = [base.low ** n, base.high ** n]
        if n % 2 == 0 and base.low <= 0 <= base.high:
            return Interval(sp.Integer(0), max(ends))
        return Interval(min(ends), max(ends))
    if isinstance(expr, sp.tanh):
        return Interval(sp.Integer(-1), sp.Integer(1))
    raise ValueError(f"no interval rule for {sp.sstr(expr)}")


class CommandBound(NamedTuple):
    """The bound of :func:`command_bound`: ``v`` [m/s] and ``omega`` [rad/s] bound |v_r| and
    |omega_r| (exact rationals), and ``terms`` each component's bound term by term (the
    acceleration term H mu_f_dot, the rest of (30) without T, and T of (32)), as text."""

    v: sp.Rational
    omega: sp.Rational
    terms: tuple[str, str]


def _law():
    """(30) with mu_ref = mu_f and its rate as symbols, and its three parts."""
    H, C, F = model_matrices()
    mu_f = sp.Matrix([_V_F, _W_F])
    rate = sp.Matrix([_VD_F, _WD_F])
    T = paper.T_32
    whole = compensation_law(mu_f, rate, H, C, F, T)
    return whole, H * rate, C * mu_f + F * mu_f, T


def command_bound(theta: Sequence[float], compensation: Mapping[str, float],
                  speeds: tuple[float, float], reference: tuple[float, float],
                  rates: tuple[float, float]) -> CommandBound:
    """The bound on |mu_r| of (30)-(32) over |v| <= speeds[0], |omega| <= speeds[1] (the
    measured speed), |v_f| <= reference[0], |omega_f| <= reference[1] (the reference
    tracked) and |mu_f_dot| <= rates, for the identified ``theta`` of (29) and the
    compensation gains (l_v, k_v, l_omega, k_omega) of (32).

    Returns
    -------
    CommandBound
        Exact rationals: every |mu_r| in the box is at most (v, omega).
    """
    whole, accel, rest, T = _law()
    numbers = {**dict(zip(th, map(_exact, theta))),
               lv: _exact(compensation["l_v"]), kv: _exact(compensation["k_v"]),
               lw: _exact(compensation["l_omega"]), kw: _exact(compensation["k_omega"])}

    def sym(b):
        q = _exact(b)
        return Interval(-q, q)

    box = {v: sym(speeds[0]), omega: sym(speeds[1]), _V_F: sym(reference[0]),
           _W_F: sym(reference[1]), _VD_F: sym(rates[0]), _WD_F: sym(rates[1])}
    total, text = [], []
    for i in range(2):
        parts = [interval_of(sp.expand(e[i].subs(numbers)), box) if e[i] != 0 else
                 Interval(sp.Integer(0), sp.Integer(0)) for e in (accel, rest)]
        tanh = abs(numbers[(lv, lw)[i]])               # |l tanh(.)| <= |l|
        assert sp.expand(whole[i] - accel[i] - rest[i] + T[i]) == 0
        bound = parts[0].magnitude + parts[1].magnitude + tanh
        total.append(bound)
        text.append(f"H mu_f_dot: {float(parts[0].magnitude):.4g}, (C + F) mu_f: "
                    f"{float(parts[1].magnitude):.4g}, T: {float(tanh):.4g}")
    return CommandBound(total[0], total[1], (text[0], text[1]))


def reachable_speeds(theta: Sequence[float], bound: tuple[sp.Rational, sp.Rational],
                     speeds: tuple[float, float]) -> bool:
    """Whether the box |v| <= speeds[0], |omega| <= speeds[1] is forward invariant for the
    model (29), H mu_dot = mu_r - (C(mu) + F(mu)) mu, under any commands with
    |v_r| <= bound[0], |omega_r| <= bound[1]: H diagonal and positive, and on each face of
    the box the drift (C + F) mu, enclosed by :func:`interval_of` over the face, at least the
    command's bound outward (v = V: drift_v >= bound_v; v = -V: drift_v <= -bound_v; the same
    for omega), so that the speed's derivative points inward, in exact arithmetic. Then a run
    that starts inside stays inside."""
    H, C, F = model_matrices()
    numbers = dict(zip(th, map(_exact, theta)))
    H = H.subs(numbers)
    if not (H.is_diagonal() and all(H[i, i] > 0 for i in range(2))):
        return False
    drift = (C * sp.Matrix([v, omega]) + F * sp.Matrix([v, omega])).subs(numbers)
    V, W = _exact(speeds[0]), _exact(speeds[1])
    sides = {v: Interval(-V, V), omega: Interval(-W, W)}
    for i, (name, end) in enumerate(((v, V), (omega, W))):
        for sign in (1, -1):
            face = {**sides, name: Interval(sign * end, sign * end)}
            enclosure = interval_of(sp.expand(drift[i]), face)
            if (enclosure.low < bound[i]) if sign > 0 else (enclosure.high > -bound[i]):
                return False
    return True
