"""A user's formulas (a controller's gain matrix and passive output, written as text in a
scenario file) read against a whitelist.

The text is parsed by Python's :mod:`ast`, every node is checked against the whitelist below,
and only then is the sympy expression built, node by node, from the checked tree. User text is
never evaluated (no ``eval``, no ``sympy.parse_expr``/``sympify`` on it). Importing this module
loads no sympy; :func:`to_sympy` does.
"""

import ast
import math

__all__ = ["FUNCTIONS", "ExpressionError", "check", "to_sympy"]

#: The functions a formula may call, with their number of arguments (None: two or more).
FUNCTIONS = {"Abs": 1, "sqrt": 1, "exp": 1, "log": 1, "tanh": 1, "atan": 1, "sin": 1, "cos": 1,
             "Min": None, "Max": None}
#: Limits that keep a formula small: characters, tree nodes, nesting depth, and the largest
#: constant exponent (a constant power is expanded exactly by sympy).
MAX_LENGTH = 2000
MAX_NODES = 400
MAX_DEPTH = 40
MAX_EXPONENT = 16

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_UNARY = {ast.USub: "-", ast.UAdd: "+"}


class ExpressionError(ValueError):
    """A formula outside the whitelist, or not a formula; the message is one line."""


def check(text, names):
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
        a string, ...), in one line.
    """
    names = set(names)
    if not isinstance(text, str):
        raise ExpressionError(f"must be a formula in a string, got {text!r}")
    if not text.strip():
        raise ExpressionError("is empty")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"is {len(text)} characters long; at most {MAX_LENGTH}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"is not a formula: {exc.msg} at column {exc.offset}") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise ExpressionError(f"has {count} terms and operators; at most {MAX_NODES}")
    _check_node(tree.body, names, 0)
    return tree


def _allowed(names):
    return ", ".join(sorted(names)) + "; functions " + ", ".join(FUNCTIONS)


def _check_node(node, names, depth):
    if depth > MAX_DEPTH:
        raise ExpressionError(f"is nested more than {MAX_DEPTH} levels deep")
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"{value!r} is not a number")
        if not math.isfinite(value) or abs(value) > 1e300:
            raise ExpressionError(f"the constant {value!r} is not a finite number")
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
        if isinstance(node.op, ast.Pow):
            exponent = _constant(node.right)
            if exponent is not None and abs(exponent) > MAX_EXPONENT:
                raise ExpressionError(f"the constant exponent {exponent!r} is larger than "
                                      f"{MAX_EXPONENT}")
        _check_node(node.left, names, depth + 1)
        _check_node(node.right, names, depth + 1)
        return
    if isinstance(node, ast.UnaryOp):
        if type(node.op) not in _UNARY:
            raise ExpressionError(f"the operator {type(node.op).__name__} is not allowed")
        _check_node(node.operand, names, depth + 1)
        return
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            raise ExpressionError(f"calling {what!r} is not allowed; functions: "
                                  + ", ".join(FUNCTIONS))
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise ExpressionError(f"{node.func.id}() takes positional arguments only")
        arity = FUNCTIONS[node.func.id]
        if (arity is not None and len(node.args) != arity) or (arity is None
                                                                 and len(node.args) < 2):
            raise ExpressionError(f"{node.func.id}() takes "
                                  f"{arity if arity else 'two or more'} argument(s), "
                                  f"got {len(node.args)}")
        for arg in node.args:
            _check_node(arg, names, depth + 1)
        return
    raise ExpressionError(f"{ast.unparse(node)!r} is not allowed ({type(node).__name__}); a "
                          "formula has numbers, names, + - * / **, parentheses and calls of "
                          + ", ".join(FUNCTIONS))


def _constant(node):
    """The value of a numeric constant, possibly negated, else None."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        value = _constant(node.operand)
        return None if value is None else -value
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return node.value
    return None


def to_sympy(text, symbols):
    """The sympy expression of ``text``, checked by :func:`check` against the names of
    ``symbols`` ({name: sympy.Symbol}) and built from the checked tree."""
    import sympy as sp

    functions = {"Abs": sp.Abs, "sqrt": sp.sqrt, "exp": sp.exp, "log": sp.log, "tanh": sp.tanh,
                 "atan": sp.atan, "sin": sp.sin, "cos": sp.cos, "Min": sp.Min, "Max": sp.Max}
    operators = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
                 ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
                 ast.Pow: lambda a, b: a ** b}

    def build(node):
        if isinstance(node, ast.Constant):
            # A decimal as the exact number written (1.5 -> 3/2), so that exact identities
            # (a curl that vanishes, a sup at a rational power) stay exact.
            return sp.Integer(node.value) if isinstance(node.value, int) else \
                sp.Rational(repr(node.value))
        if isinstance(node, ast.Name):
            return symbols[node.id]
        if isinstance(node, ast.BinOp):
            return operators[type(node.op)](build(node.left), build(node.right))
        if isinstance(node, ast.UnaryOp):
            value = build(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        return functions[node.func.id](*(build(a) for a in node.args))   # a checked ast.Call

    return build(check(text, symbols).body)
