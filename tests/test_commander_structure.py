"""The commander's house: its modules import each other without a cycle, the mode changes in
one method, and the parts ask the commander for changes instead of assigning its attributes.

Read from the source (AST), so a new import or assignment that breaks a rule fails here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import fomav.commander

PKG = "fomav.commander"
ROOT = Path(fomav.commander.__file__).parent
PARTS = ("mission.py", "failsafe.py", "offboard.py", "commands.py")


def _tree(name: str) -> ast.Module:
    return ast.parse((ROOT / name).read_text(), filename=name)


def _imports(mod: ast.Module) -> set[str]:
    """Modules of the package one module imports, anywhere (also under TYPE_CHECKING)."""
    out = set()
    for node in ast.walk(mod):
        if isinstance(node, ast.ImportFrom) and node.module:
            base = node.module if node.level == 0 else f"{PKG}.{node.module}"
            if base == PKG:  # from fomav.commander import commands
                out |= {f"{PKG}.{a.name}" for a in node.names}
            elif base.startswith(PKG + "."):
                out.add(base)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith(PKG + ".")}
    return out


def _graph() -> dict[str, set[str]]:
    mods = {f"{PKG}.{p.stem}": p.name for p in ROOT.glob("*.py") if p.stem != "__init__"}
    return {m: _imports(_tree(f)) & mods.keys() for m, f in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (as a path), or None."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state and (found := visit(n)) is not None:
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)) is not None:
            return found
    return None


def _assigned_attrs(node: ast.AST) -> list[ast.Attribute]:
    """Attribute targets of the assignments under ``node`` (tuple targets unpacked)."""
    out = []
    for n in ast.walk(node):
        targets = n.targets if isinstance(n, ast.Assign) else \
            [n.target] if isinstance(n, ast.AugAssign | ast.AnnAssign) else []
        for t in targets:
            out += [e for e in (t.elts if isinstance(t, ast.Tuple) else [t])
                    if isinstance(e, ast.Attribute)]
    return out


def test_the_cycle_check_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_commander_modules_import_each_other_without_a_cycle() -> None:
    graph = _graph()
    assert f"{PKG}.commands" in graph and f"{PKG}.commands" in graph[f"{PKG}.commander"]
    assert _cycle(graph) is None, f"import cycle: {' -> '.join(_cycle(graph) or [])}"
    for part in PARTS:  # the parts know the commander only through its port
        assert f"{PKG}.commander" not in graph[f"{PKG}.{part[:-3]}"], part


def test_the_mode_changes_in_one_method() -> None:
    cls = next(n for n in _tree("commander.py").body
               if isinstance(n, ast.ClassDef) and n.name == "Commander")
    writers = {f.name for f in cls.body if isinstance(f, ast.FunctionDef)
               and any(a.attr == "mode" for a in _assigned_attrs(f))}
    assert writers == {"__init__", "_switch"}


def test_the_parts_assign_no_attribute_of_the_commander() -> None:
    for part in PARTS:
        for a in _assigned_attrs(_tree(part)):
            v = a.value
            of_commander = (isinstance(v, ast.Name) and v.id == "c") or (
                isinstance(v, ast.Attribute) and v.attr == "c")
            assert not of_commander, f"{part}:{a.lineno} assigns {ast.unparse(a)}"
