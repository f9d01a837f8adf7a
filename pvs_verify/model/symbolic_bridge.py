"""Turning the derived sympy expressions into casadi expressions (no retyping).

A small tree walk over the sympy expression: every node type that the derivations produce has a
casadi counterpart; anything else raises, so a new construct cannot slip through unconverted.
"""

from collections.abc import Mapping
from typing import Any

import casadi as ca
import sympy as sp

__all__ = ["to_casadi"]

_FUNCTIONS = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.atan: ca.atan, sp.asin: ca.asin,
    sp.tanh: ca.tanh, sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
    sp.sec: lambda x: 1 / ca.cos(x),
}


def to_casadi(expr: Any, env: Mapping[Any, Any]) -> ca.SX:

    """Convert ``expr`` (sympy Expr or Matrix) with ``env`` mapping sympy symbols to casadi SX."""
    if isinstance(expr, sp.MatrixBase):
        rows = [ca.horzcat(*[to_casadi(expr[i, j], env) for j in range(expr.cols)])
                for i in range(expr.rows)]
        return ca.vertcat(*rows)
    return _walk(sp.sympify(expr), env)


def _walk(e, env):
    if e.is_Symbol:
        try:
            return env[e]
        except KeyError:
            raise KeyError(f"symbol {e} has no casadi counterpart in the environment") from None
    if e.is_Number or e in (sp.pi, sp.E):
        return ca.SX(float(e))
    if e.is_Add:
        out = _walk(e.args[0], env)
        for a in e.args[1:]:
            out = out + _walk(a, env)
        return out
    if e.is_Mul:
        out = _walk(e.args[0], env)
        for a in e.args[1:]:
            out = out * _walk(a, env)
        return out
    if e.is_Pow:
        base, exp = e.args
        b = _walk(base, env)
        if exp == sp.Rational(1, 2):
            return ca.sqrt(b)
        if exp.is_Integer:
            n = int(exp)
            return b ** n if n > 0 else 1 / b ** (-n)
        return b ** _walk(exp, env)
    if isinstance(e, sp.atan2):
        return ca.atan2(_walk(e.args[0], env), _walk(e.args[1], env))
    for sym_fn, ca_fn in _FUNCTIONS.items():
        if isinstance(e, sym_fn):
            return ca_fn(_walk(e.args[0], env))
    raise TypeError(f"no casadi conversion for {type(e).__name__}: {e}")
