"""A user's formulas (a controller's gain matrix and passive output, written as text in a
scenario file) read against a whitelist, and decided or refused.

The text is parsed by Python's :mod:`ast`, every node is checked against the whitelist below,
and only then is the sympy expression built, node by node, from the checked tree. User text is
never evaluated (no ``eval``, no ``sympy.parse_expr``/``sympify`` on it). Importing this module
loads no sympy; :func:`to_sympy` does.

What is refused, in one line naming the reason (:class:`ExpressionError`):

- what the whitelist does not hold (names, calls, operators), and formulas beyond
  :data:`MAX_LENGTH` characters, :data:`MAX_NODES` nodes or :data:`MAX_DEPTH` levels;
- a number written with more than :data:`MAX_DIGITS` digits, and any constant (written, or
  computed from written ones) whose magnitude is outside what a double holds
  (:data:`MAGNITUDE`: 1e-300 to 1e300, or zero);
- a power whose exponent is not a number of magnitude at most :data:`MAX_EXPONENT`: the
  exponent must fold to an exact number (``x**(1/3)``, ``x**(2**3)``; not ``x**k1``), and the
  check is made again after sympy's automatic evaluation (``(x**4)**8`` is ``x**32``);
- after that evaluation (:func:`judge`), a formula that is not finite (``1/0``,
  ``k1/(x_m - x_m)``) or not real (``k1*sqrt(-1)``) whatever the point, and one of more than
  :data:`MAX_TERMS` terms.

Decimals are read exactly as written (``0.1000000000000000000001`` is that number, not the
nearest double; ``1e-310`` is refused, not read as 0), so that exact identities (a curl that
vanishes, a sup at a rational power) stay exact.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from .quoting import number as short

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["FUNCTIONS", "ExpressionError", "check_formula", "to_sympy", "judge", "literal",
           "MAX_LENGTH", "MAX_NODES", "MAX_DEPTH", "MAX_EXPONENT", "MAX_DIGITS", "MAGNITUDE",
           "MAX_TERMS"]

#: The functions a formula may call, with their number of arguments (None: 2 to MAX_ARGS).
FUNCTIONS = {"Abs": 1, "sqrt": 1, "exp": 1, "log": 1, "tanh": 1, "atan": 1, "sin": 1, "cos": 1,
             "Min": None, "Max": None}
#: Limits that keep a formula small and decidable: characters, tree nodes, nesting depth, the
#: largest exponent (a constant power is expanded exactly by sympy), the digits of a written
#: number, the magnitude of every constant (what a double holds) and the terms once evaluated.
MAX_LENGTH = 2000
MAX_NODES = 400
MAX_DEPTH = 40
MAX_EXPONENT = 16
MAX_DIGITS = 40
MAGNITUDE = (Fraction(1, 10 ** 300), Fraction(10 ** 300))
MAX_TERMS = 5000
#: The largest power of ten a written number may carry (beyond it no digits bring it back
#: into :data:`MAGNITUDE`); the arguments of a function of a constant at most
#: :data:`MAX_ARGUMENT` in magnitude (exp overflows a double beyond 709); at most
#: :data:`MAX_ARGS` arguments of Min and Max.
MAX_WRITTEN_EXPONENT = 400
#: How a refusal for size says what a double holds.
_DOUBLE = "what a double holds (1e-300 to 1e+300 in magnitude, or 0)"
MAX_ARGUMENT = 700
MAX_ARGS = 16

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_UNARY = {ast.USub: "-", ast.UAdd: "+"}


class ExpressionError(ValueError):
    """A formula outside the whitelist, or not a formula; the message is one line."""


def check_formula(text: object, names: Iterable[str]) -> ast.Expression:
    """The parsed tree of ``text`` once every node is allowed.

    Parameters
    ----------
    text : str
        A formula in Python syntax: numbers, the ``names``, ``+ - * / **``, parentheses and
        calls of :data:`FUNCTIONS`.
    names : iterable of str
        The symbols it may use.

    Returns
    -------
    ast.Expression

    Raises
    ------
    ExpressionError
        Naming what is not allowed (an unknown name, an attribute, a call of another function,
        a string, a number out of range, an exponent that is not a small number, ...), in one
        line.
    """
    names = set(names)
    if not isinstance(text, str):
        raise ExpressionError(f"must be a formula in a string, got {type(text).__name__}")
    if not text.strip():
        raise ExpressionError("is empty")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"is {len(text)} characters long; at most {MAX_LENGTH}")
    source = text.strip()
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"is not a formula: {exc.msg} at column {exc.offset}") from None
    except ValueError as exc:                # e.g. an integer literal too long to convert
        raise ExpressionError(f"is not a formula: {exc}") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise ExpressionError(f"has {count} terms and operators; at most {MAX_NODES}")
    _check_node(tree.body, names, 0, source)
    return tree


def _allowed(names: Iterable[str]) -> str:
    return ", ".join(sorted(names)) + "; functions " + ", ".join(FUNCTIONS)


def literal(node: ast.Constant, source: str) -> Fraction:
    """The exact value of a number written in ``source`` (a checked :class:`ast.Constant`):
    an int as it is, a decimal as the digits written (not the nearest double)."""
    value = node.value
    if isinstance(value, int):
        return Fraction(value)
    written = (ast.get_source_segment(source, node) or repr(value)).replace("_", "").lower()
    mantissa, _, exponent = written.partition("e")
    if exponent and abs(int(exponent)) > MAX_WRITTEN_EXPONENT:   # before 10**exponent is made
        raise ExpressionError(f"the number {written} is outside {_DOUBLE}")
    return Fraction(mantissa) * Fraction(10) ** int(exponent or 0)


def _in_range(value: Fraction, what: str) -> None:
    low, high = MAGNITUDE
    if value != 0 and not low <= abs(value) <= high:
        raise ExpressionError(f"{what} {short(value)} is outside {_DOUBLE}")


def _power_in_range(base: Fraction, exponent: Fraction, shown: str) -> None:
    """Refuse ``base ** exponent`` (exact numbers) before computing it where its magnitude
    would leave :data:`MAGNITUDE` (estimated from the bit lengths)."""
    if base == 0:
        return
    size = abs(base)
    log2 = size.numerator.bit_length() - size.denominator.bit_length()
    if abs(log2 * float(exponent)) > 1100:                  # 2^1100 > 1e300 with room
        raise ExpressionError(f"{shown!r} is outside {_DOUBLE}")


def _check_node(node, names, depth, source):
    if depth > MAX_DEPTH:
        raise ExpressionError(f"is nested more than {MAX_DEPTH} levels deep")
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"{value!r} is not a number")
        written = ast.get_source_segment(source, node) or ""
        digits = sum(ch.isdigit() for ch in written.lower().split("e")[0])
        if digits > MAX_DIGITS:
            raise ExpressionError(f"a number is written with {digits} digits; at most "
                                  f"{MAX_DIGITS}")
        _in_range(literal(node, source), "the number")
        return
    if isinstance(node, ast.Name):
        if node.id not in names:
            hint = " (a function must be called)" if node.id in FUNCTIONS else ""
            raise ExpressionError(f"unknown name {node.id!r}{hint}; allowed: {_allowed(names)}")
        return
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _BINARY:
            raise ExpressionError(f"the operator {type(node.op).__name__} is not allowed "
                                  "(only + - * / **)")
        for child in (node.left, node.right):    # a chain of one operator (a sum) is flat
            same = isinstance(child, ast.BinOp) and type(child.op) is type(node.op)
            _check_node(child, names, depth + (not same), source)
        if isinstance(node.op, ast.Pow):
            exponent = _fold(node.right, source)
            if exponent is None:
                raise ExpressionError(f"the exponent of {ast.unparse(node)[:60]!r} is not a "
                                      f"number (an exponent is a number of magnitude at most "
                                      f"{MAX_EXPONENT})")
            if abs(exponent) > MAX_EXPONENT:
                raise ExpressionError(f"the exponent {short(exponent)} is larger than "
                                      f"{MAX_EXPONENT}")
        _fold(node, source)                 # a constant part is computed once, within range
        return
    if isinstance(node, ast.UnaryOp):
        if type(node.op) not in _UNARY:
            raise ExpressionError(f"the operator {type(node.op).__name__} is not allowed")
        _check_node(node.operand, names, depth + 1, source)
        return
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            raise ExpressionError(f"calling {what!r} is not allowed; functions: "
                                  + ", ".join(FUNCTIONS))
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise ExpressionError(f"{node.func.id}() takes positional arguments only")
        arity = FUNCTIONS[node.func.id]
        if (arity is not None and len(node.args) != arity) or (
                arity is None and not 2 <= len(node.args) <= MAX_ARGS):
            raise ExpressionError(f"{node.func.id}() takes "
                                  f"{arity if arity else f'2 to {MAX_ARGS}'} argument(s), "
                                  f"got {len(node.args)}")
        for arg in node.args:
            _check_node(arg, names, depth + 1, source)
        return
    raise ExpressionError(f"{ast.unparse(node)!r} is not allowed ({type(node).__name__}); a "
                          "formula has numbers, names, + - * / **, parentheses and calls of "
                          + ", ".join(FUNCTIONS))


def _fold(node, source):
    """The exact value of a part of a checked tree made of numbers, + - * / and powers with a
    whole exponent, or None where it holds anything else (a name, a call, a fractional power).
    A division by zero, a negative number to a fractional power, and a value outside
    :data:`MAGNITUDE` are refused; a power is computed only once its exponent is known to be
    small."""
    if isinstance(node, ast.Constant):
        return literal(node, source)
    if isinstance(node, ast.UnaryOp):
        value = _fold(node.operand, source)
        return None if value is None else (-value if isinstance(node.op, ast.USub) else value)
    if not isinstance(node, ast.BinOp):
        return None
    left, right = _fold(node.left, source), _fold(node.right, source)
    if left is None or right is None:
        return None
    shown = ast.unparse(node)[:60]
    if isinstance(node.op, ast.Pow):
        if abs(right) > MAX_EXPONENT:
            raise ExpressionError(f"the exponent {short(right)} is larger than {MAX_EXPONENT}")
        if left == 0 and right < 0:
            raise ExpressionError(f"{shown!r} divides by zero: the formula is not finite")
        if right.denominator != 1:
            if left < 0:
                raise ExpressionError(f"{shown!r} is not real")
            return None                        # irrational in general: sympy evaluates it
        _power_in_range(left, right, shown)
        value = left ** int(right)
    elif isinstance(node.op, ast.Div):
        if right == 0:
            raise ExpressionError(f"{shown!r} divides by zero: the formula is not finite")
        value = left / right
    elif isinstance(node.op, ast.Mult):
        value = left * right
    elif isinstance(node.op, ast.Add):
        value = left + right
    else:
        value = left - right
    _in_range(value, "the constant")
    return value


def to_sympy(text: str, symbols: Mapping[str, sp.Symbol]) -> sp.Expr:
    """The sympy expression of ``text``, checked by :func:`check_formula` against the names of
    ``symbols`` ({name: sympy.Symbol}), built from the checked tree, and judged after sympy's
    automatic evaluation (:func:`judge`)."""
    import sympy as sp

    functions = {"Abs": sp.Abs, "sqrt": sp.sqrt, "exp": sp.exp, "log": sp.log, "tanh": sp.tanh,
                 "atan": sp.atan, "sin": sp.sin, "cos": sp.cos, "Min": sp.Min, "Max": sp.Max}
    operators = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
                 ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
                 ast.Pow: lambda a, b: a ** b}
    tree = check_formula(text, symbols)
    source = text.strip()

    def build(node):
        if isinstance(node, ast.Constant):
            value = literal(node, source)          # the exact number written (1.5 -> 3/2)
            return sp.Rational(value.numerator, value.denominator)
        if isinstance(node, ast.Name):
            return symbols[node.id]
        if isinstance(node, ast.UnaryOp):
            value = build(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        shown = ast.unparse(node)[:60]
        if isinstance(node, ast.BinOp):
            left, right = build(node.left), build(node.right)
            if isinstance(node.op, ast.Pow) and left.is_Rational and right.is_Rational:
                _power_in_range(Fraction(int(left.p), int(left.q)),
                                Fraction(int(right.p), int(right.q)), shown)
            result = _evaluated(lambda: operators[type(node.op)](left, right), shown)
        else:                                       # a checked ast.Call
            args = [build(a) for a in node.args]
            for arg in args:
                if arg.is_number and node.func.id not in ("Abs", "Min", "Max", "sqrt", "log"):
                    _argument_in_range(arg, node.func.id, shown)
            result = _evaluated(lambda: functions[node.func.id](*args), shown)
        if result.is_Rational:                     # a constant sympy computed, within range
            _in_range(Fraction(int(result.p), int(result.q)), f"{shown!r} =")
        return result

    return judge(build(tree.body))


def _evaluated(make, shown):
    """``make()``, sympy's automatic evaluation of one step, with sympy's refusals (a
    comparison of a complex number in Max, ...) as :class:`ExpressionError`."""
    try:
        return make()
    except (ValueError, TypeError, ZeroDivisionError, ArithmeticError) as exc:
        raise ExpressionError(f"{shown!r} cannot be evaluated: "
                              f"{(str(exc).splitlines() or [type(exc).__name__])[0][:80]}") \
            from None


def _argument_in_range(arg, name, shown):
    """A constant argument of exp, sin, cos, tanh or atan at most :data:`MAX_ARGUMENT` in
    magnitude (and finite, real), judged before the function is evaluated."""
    value = _magnitude(arg)
    if value is None or value > MAX_ARGUMENT:
        raise ExpressionError(f"{shown!r}: the argument of {name} is a constant beyond "
                              f"{MAX_ARGUMENT} in magnitude (or not a finite real number)")


def _magnitude(number):
    """|number| of a sympy number as a float (inf beyond a double), None if not real."""
    import sympy as sp

    value = sp.N(number, 20)
    if not value.is_real:
        return None
    try:
        return abs(float(value))
    except (OverflowError, TypeError, ValueError):
        return None


def judge(expr: sp.Expr) -> sp.Expr:
    """``expr`` (a formula built by :func:`to_sympy`) once sympy's automatic evaluation has
    left it finite, real, with small exponents, constants a double holds and at most
    :data:`MAX_TERMS` terms; else :class:`ExpressionError` saying which."""
    import sympy as sp

    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise ExpressionError("is not finite at any point (once simplified it divides by zero: "
                              f"{sp.sstr(expr)[:60]})")
    if expr.has(sp.I):
        raise ExpressionError("is not real at any point (once simplified it holds the imaginary "
                              f"unit: {sp.sstr(expr)[:60]})")
    allowed = (sp.Symbol, sp.Number, sp.NumberSymbol, sp.Add, sp.Mul, sp.Pow, sp.Abs, sp.exp,
               sp.log, sp.tanh, sp.atan, sp.sin, sp.cos, sp.Max, sp.Min)
    for part in sp.preorder_traversal(expr):
        if not isinstance(part, allowed):           # e.g. AccumBounds from atan(1/0)
            raise ExpressionError(f"is not a finite real function once simplified (it holds "
                                  f"{type(part).__name__})")
    terms = sum(1 for _ in sp.preorder_traversal(expr))
    if terms > MAX_TERMS:
        raise ExpressionError(f"has {terms} terms once simplified; at most {MAX_TERMS}")
    for power in expr.atoms(sp.Pow):
        exponent = power.exp
        if not exponent.is_Rational or abs(exponent) > MAX_EXPONENT:
            shown = (short(Fraction(int(exponent.p), int(exponent.q))) if exponent.is_Rational
                     else sp.sstr(exponent)[:40])
            raise ExpressionError(f"the exponent {shown} (once simplified) is not a number of "
                                  f"magnitude at most {MAX_EXPONENT}")
    for number in expr.atoms(sp.Rational):
        _in_range(Fraction(int(number.p), int(number.q)), "the constant (once simplified)")
    low, high = MAGNITUDE
    for part in sp.preorder_traversal(expr):          # exp(1000), log(0), sqrt(2) - 2, ...
        if part.is_number and not part.is_Rational:
            value = _magnitude(part)
            if value is None or not (value == 0 or float(low) <= value <= float(high)):
                raise ExpressionError(f"{sp.sstr(part)[:40]} is not a finite real number of "
                                      f"{_DOUBLE}")
    return expr
