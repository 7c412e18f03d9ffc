"""The architecture's one hard rule: ``sim`` and the flight controller share only MAVLink.

Checked on the source (AST imports), so a new module cannot slip through:
* nothing in ``sim/`` imports ``fomav``;
* nothing in the flight-controller side of ``fomav/`` imports ``sim``, except the
  orchestration layer that by definition starts or embeds the simulator;
* ``mavshared/`` imports neither.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Orchestration: the in-process loop and runners, the CLI dispatch of `fomav sim`,
# and the results/tuning commands that fly the in-process loop.
ORCHESTRATION = {
    "fomav/scenario/inprocess.py",
    "fomav/scenario/sitl_runner.py",
    "fomav/scenario/simcheck.py",
    "fomav/commands/sim.py",
    "fomav/commands/scenario.py",
    "fomav/commands/results.py",
    "fomav/commands/tune.py",
    "fomav/tuning.py",
}


def imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def test_sim_never_imports_fomav():
    offenders = [str(p.relative_to(ROOT)) for p in sources("sim") if "fomav" in imported_roots(p)]
    assert offenders == []


def test_flight_controller_never_imports_sim():
    offenders = [
        rel
        for p in sources("fomav")
        if (rel := str(p.relative_to(ROOT))) not in ORCHESTRATION and "sim" in imported_roots(p)
    ]
    assert offenders == []


def test_mavshared_imports_neither_side():
    offenders = [
        str(p.relative_to(ROOT))
        for p in sources("mavshared")
        if imported_roots(p) & {"sim", "fomav"}
    ]
    assert offenders == []


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The project modules ``path`` imports anywhere (functions and TYPE_CHECKING included)."""
    name = _module_name(path)
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = name.split(".")[: len(name.split(".")) - node.level
                                         + (path.name == "__init__.py")]
                base = ".".join(parent + ([base] if base else []))
            names = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        for n in names:
            while n and n not in modules:
                n = n.rpartition(".")[0]
            if n and n != name:
                out.add(n)
    return out


def test_the_imports_have_no_cycles() -> None:
    """Every module can be read after the ones it imports: the parts form a hierarchy."""
    import graphlib

    files = [p for pkg in ("fomav", "sim", "mavshared") for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module_name(p) for p in files}
    graph = {_module_name(p): _imports(p, modules) for p in files}
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        raise AssertionError(f"import cycle: {' -> '.join(exc.args[1])}") from None
