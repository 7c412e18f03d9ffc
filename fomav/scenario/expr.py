"""A tiny arithmetic parser for times written like ``"8*pi"`` or ``"5/7*pi"``.

The paper writes its windows and durations in multiples of π. ``sim`` has its own
parser for disturbance windows (``sim/disturbances.py``); the flight-controller
side must not import ``sim``, so the scenario schema keeps this one (numbers,
``pi``, ``+ - * / **`` and parentheses, nothing else: no names, no calls).
"""

from __future__ import annotations

import ast
import math
import operator

_BINARY = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_NAMES = {"pi": math.pi}


class ExpressionError(ValueError):
    """The text is not a number or an allowed arithmetic expression."""


def _eval(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _NAMES:
        return _NAMES[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_eval(node.left), _eval(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_eval(node.operand))
    raise ExpressionError("only numbers, pi, + - * / ** and parentheses are allowed")


def evaluate(text: str) -> float:
    """Value of ``text`` (e.g. ``"5/7*pi"``); :class:`ExpressionError` if not allowed."""
    if len(text) > 200:
        raise ExpressionError("expression longer than 200 characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ExpressionError(f"cannot parse {text!r}") from None
    try:
        value = _eval(tree.body)
    except (ZeroDivisionError, OverflowError) as exc:
        raise ExpressionError(f"{text!r}: {exc}") from None
    if isinstance(value, complex) or not math.isfinite(value):
        raise ExpressionError(f"{text!r} is not a finite real number")
    return value
