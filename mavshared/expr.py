"""Numbers written as text in scenario files: ``"8*pi"``, ``"5/7*pi"``, ``"inf"``.

The paper writes its windows and durations in multiples of π, so every number
of a scenario (the flight controller's keys and the simulator's alike) may be
such an expression. One evaluator for both sides, so that a value means the
same wherever it is written (docs/scenarios.md, "Numbers"): numbers, ``pi``,
``inf``, ``+ - * / **`` and parentheses, nothing else (no other names, no
calls, no attributes), at most :data:`MAX_LENGTH` characters. The result is a
real number, possibly infinite (``end: inf``); keys that must be finite say so
in their own check. ``nan`` results (``inf - inf``) are errors.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable

MAX_LENGTH = 200  # characters
_BINARY: dict[type, Callable[[float, float], float]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY: dict[type, Callable[[float], float]] = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_NAMES = {"pi": math.pi, "inf": math.inf}


class ExpressionError(ValueError):
    """The text is not a number or an allowed arithmetic expression (one line, why)."""


def _eval(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _NAMES:
        return _NAMES[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_eval(node.left), _eval(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_eval(node.operand))
    raise ExpressionError("only numbers, pi, inf, + - * / ** and parentheses are allowed")


def evaluate(text: str) -> float:
    """Value of ``text`` (e.g. ``"5/7*pi"``); :class:`ExpressionError` if not allowed."""
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError):  # ValueError: a NUL byte in the text
        raise ExpressionError(f"cannot parse {text!r}") from None
    try:
        value = _eval(tree.body)
    except (ZeroDivisionError, OverflowError) as exc:
        raise ExpressionError(f"{text!r}: {exc}") from None
    if isinstance(value, complex) or math.isnan(value):
        raise ExpressionError(f"{text!r} is not a real number")
    return value
