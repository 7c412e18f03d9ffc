"""Typed reading of a YAML tree with one-line errors that name file, line and key path.

The scenario schema (and every entry type registered with it) reads its values
through these helpers so that each violation reads the same way::

    scenarios/x.yaml:12: key 'rates.control': must divide rates.physics (1000), got 300

Line numbers come from yaml's node marks, collected once when the file is read.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from fomav.errors import UserError
from fomav.yamlfile import LOADER
from mavshared.expr import ExpressionError, evaluate

KeyPath = tuple[str | int, ...]
Vec3 = tuple[float, float, float]


def format_path(path: KeyPath) -> str:
    """``("reference", "center", 0)`` -> ``reference.center[0]``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text or "<top level>"


def _collect_marks(node: yaml.Node, path: KeyPath, marks: dict[KeyPath, int], ctx: Ctx) -> None:
    marks.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        seen: set[Any] = set()
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            if key in seen:
                line = key_node.start_mark.line + 1
                raise UserError(f"{ctx.source}:{line}: key '{format_path(path + (key,))}': "
                                "appears twice (each key once)")
            seen.add(key)
            marks[path + (key,)] = key_node.start_mark.line + 1
            _collect_marks(value_node, path + (key,), marks, ctx)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _collect_marks(item, path + (i,), marks, ctx)


class Ctx:
    """Where values come from (file and line marks): makes the error messages."""

    def __init__(self, source: str | Path, marks: dict[KeyPath, int] | None = None) -> None:
        self.source = Path(source)
        self.marks = marks or {}

    def line(self, path: KeyPath) -> int | None:
        """Line of the deepest part of ``path`` that the file has (1-based)."""
        for n in range(len(path), -1, -1):
            if path[:n] in self.marks:
                return self.marks[path[:n]]
        return None

    def error(self, path: KeyPath, expected: str) -> UserError:
        line = self.line(path)
        where = f"{self.source}:{line}" if line else f"{self.source}"
        return UserError(f"{where}: key '{format_path(path)}': {expected}")


def load_yaml(path: str | Path, what: str = "scenario") -> tuple[Any, Ctx]:
    """Parse a YAML file into plain data plus a :class:`Ctx` with line marks."""
    source = Path(path)
    try:
        text = source.read_text()
    except FileNotFoundError:
        raise UserError(f"{source}: {what} file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise UserError(f"{source}: cannot read {what} file ({exc.__class__.__name__})") from None
    ctx = Ctx(source)
    try:
        node = yaml.compose(text, Loader=LOADER)
        data = yaml.load(text, Loader=LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark else str(source)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise UserError(f"{where}: not valid YAML ({problem})") from None
    if node is not None:
        _collect_marks(node, (), ctx.marks, ctx)
    return data, ctx


# --- typed readers ---------------------------------------------------------------

def mapping(ctx: Ctx, value: Any, path: KeyPath, allowed: Iterable[str],
            required: Iterable[str] = ()) -> dict[str, Any]:
    """A mapping whose keys are all in ``allowed`` and include ``required``."""
    if not isinstance(value, Mapping):
        raise ctx.error(path, f"must be a mapping, got {_show(value)}")
    allowed = list(allowed)
    for key in value:
        if key not in allowed:
            raise ctx.error(path + (str(key),),
                            f"unknown key (expected one of: {', '.join(allowed)})")
    for key in required:
        if key not in value:
            raise ctx.error(path, f"missing required key '{key}'")
    return dict(value)


def number(ctx: Ctx, value: Any, path: KeyPath, lo: float | None = None,
           hi: float | None = None, lo_open: bool = False, expr: bool = True) -> float:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``); ``"5/7*pi"`` if ``expr``."""
    if isinstance(value, str) and expr:
        try:
            value = evaluate(value)
        except ExpressionError as exc:
            raise ctx.error(path, f"must be a number or an expression like '8*pi' "
                            f"({exc})") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ctx.error(path, f"must be a number, got {_show(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise ctx.error(path, f"must be finite, got {value}")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise ctx.error(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {value:g}")
    if hi is not None and value > hi:
        raise ctx.error(path, f"must be <= {hi:g}, got {value:g}")
    return value


def integer(ctx: Ctx, value: Any, path: KeyPath, lo: int | None = None,
            hi: int | None = None) -> int:
    """An integer in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ctx.error(path, f"must be an integer, got {_show(value)}")
    if lo is not None and value < lo:
        raise ctx.error(path, f"must be >= {lo}, got {value}")
    if hi is not None and value > hi:
        raise ctx.error(path, f"must be <= {hi}, got {value}")
    return value


def string(ctx: Ctx, value: Any, path: KeyPath, choices: Iterable[str] | None = None) -> str:
    """A non-empty string, optionally one of ``choices``."""
    if not isinstance(value, str) or not value:
        raise ctx.error(path, f"must be a non-empty string, got {_show(value)}")
    if choices is not None:
        choices = list(choices)
        if value not in choices:
            raise ctx.error(path, f"must be one of {', '.join(choices)}, got {value!r}")
    return value


def vec3(ctx: Ctx, value: Any, path: KeyPath, bound: float | None = None) -> Vec3:
    """Three numbers ``[a, b, c]``, each ``|v| <= bound`` if given."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ctx.error(path, f"must be a list of 3 numbers, got {_show(value)}")
    lo = -bound if bound is not None else None
    x, y, z = (number(ctx, v, path + (i,), lo=lo, hi=bound) for i, v in enumerate(value))
    return (x, y, z)


def sequence(ctx: Ctx, value: Any, path: KeyPath) -> list[Any]:
    """A YAML list."""
    if not isinstance(value, list):
        raise ctx.error(path, f"must be a list, got {_show(value)}")
    return value


def _show(value: Any) -> str:
    """Short description of a wrong value for an error line."""
    kind = {dict: "a mapping", list: "a list", type(None): "nothing (null)"}.get(type(value))
    if kind:
        return kind
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
