"""Which modules of the per-step core run compiled, and the switch to run them as Python.

The per-step core (``CORE_MODULES``) is plain, type-annotated Python that
Cython compiles in pure-Python mode when fomav is installed (``setup.py``):
each algorithm has one source, and that source also runs unchanged as
Python. Python's import system prefers the compiled extension beside a
``.py``; this module's finder overrides that choice, once per process at the
first core import, for all of them (:func:`runs_as_source`):

* ``FOMAV_PURE_PYTHON=1`` in the environment: every core module is imported
  from its ``.py`` (tests compare the two; a debugger can step through it);
* a ``.py`` written over a second after its compiled extension (edited since
  the last build; an install writes the two a moment apart), or one with no
  extension: the source runs, so an edit is never shadowed by stale machine
  code (``make core`` rebuilds what is stale), and so does every
  core module joined to it by cimports (``cython.cimports.<module>``: C-level
  calls declared in a ``.pxd``), either way: a compiled module cannot call into
  one that is not compiled, and a module running as source imports by Python
  what it cimports compiled, which cannot reach ``cdef`` members. The core's
  cimports join most of it, so an edit runs most of the core as Python until
  the rebuild (``fomav`` says so in one line).

It is installed by ``mavshared/__init__.py``, which both sides import before
any core module. ``python -m mavshared`` prints the state of each.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import os
import re
import sys
from pathlib import Path
from types import ModuleType

ENV_PURE = "FOMAV_PURE_PYTHON"

# The modules compiled by setup.py: the per-step path of the simulator, the flight
# controller and the in-process loop (docs/performance.md says why these).
CORE_MODULES: tuple[str, ...] = (
    "sim.model",
    "sim.rotors",
    "sim.sensors",
    "sim.stochastic",
    "mavshared.codec",
    "mavshared.frames",
    "mavshared.scaling",
    "mavshared.units",
    "fomav.fractional.operators",
    "fomav.control.fields",
    "fomav.control.sliding",
    "fomav.control.foritsm",
    "fomav.control.feng2014",
    "fomav.control.pid",
    "fomav.control.mixer",
    "fomav.control.stack",
    "fomav.estimator.rate_derivative",
    "fomav.estimator.attitude",
    "fomav.estimator.position",
    "fomav.estimator.estimator",
    "fomav.estimator.state",
    "fomav.estimator.validity",
    "fomav.commander.failsafe",
    "fomav.commander.position_loss",
    "fomav.params.store",
    "fomav.scenario.reference",
    "fomav.scenario.result",
    "fomav.scenario.inprocess",
    "fomav.fc.record",
    "fomav.fc.sources",
    "fomav.fc.logrecords",
    "fomav.fc.flightlog",
    "fomav.log.chunk",
)


def pure_python_forced() -> bool:
    """True when the environment asks for the core as plain Python."""
    return os.environ.get(ENV_PURE, "") not in ("", "0")


_CIMPORT = re.compile(r"cython\.cimports\.([\w.]+)")
# The folder holding sim/, mavshared/, fomav/ (here: setup.py runs this file on its own).
TREE = Path(__file__).resolve().parents[1]


def _files(name: str) -> tuple[Path, Path | None]:
    """A core module's source and its compiled extension (None: not built)."""
    source = TREE.joinpath(*name.split(".")).with_suffix(".py")
    ext = (source.with_suffix(suffix) for suffix in importlib.machinery.EXTENSION_SUFFIXES)
    return source, next((p for p in ext if p.exists()), None)


# A source is edited when written this much after its extension: an install from a wheel
# writes each .py a moment after its extension (names in order: .cpython-311-...so < .py).
EDIT_SLACK_S = 1.0


def stale() -> tuple[list[str], list[str]]:
    """``(unbuilt, edited)``: core modules with a source and no compiled extension beside
    it, and those whose source was written over ``EDIT_SLACK_S`` after their extension
    (one look at the files; nothing is imported)."""
    unbuilt, edited = [], []
    for name in CORE_MODULES:
        source, ext = _files(name)
        if not source.exists():
            continue
        if ext is None:
            unbuilt.append(name)
        elif source.stat().st_mtime > ext.stat().st_mtime + EDIT_SLACK_S:
            edited.append(name)
    return unbuilt, edited


def _linked(names: set[str]) -> frozenset[str]:
    """``names`` and every core module joined to one of them by cimports, either way.

    Why both ways: a compiled module cannot call into a module that runs as source
    (C calls need its compiled types), and a module that runs as source imports by
    Python what it cimports when compiled, which cannot reach ``cdef`` members.
    """
    edges: dict[str, set[str]] = {name: set() for name in CORE_MODULES}
    for name in CORE_MODULES:
        source, _ = _files(name)
        text = source.read_text(encoding="utf-8") if source.exists() else ""
        for dep in set(_CIMPORT.findall(text)) & edges.keys() - {name}:
            edges[name].add(dep)
            edges[dep].add(name)
    out, todo = set(names), list(names)
    while todo:
        for other in edges[todo.pop()] - out:
            out.add(other)
            todo.append(other)
    return frozenset(out)


def runs_as_source() -> frozenset[str]:
    """The core modules that run from their source in this process (nothing is imported)."""
    if pure_python_forced():
        return frozenset(CORE_MODULES)
    unbuilt_now, edited_now = stale()
    behind = {*unbuilt_now, *edited_now}
    return _linked(behind) if behind else frozenset()


class _CoreFinder:
    """Finds a core module's compiled extension, or its source where that must win.

    Decided once, at the first core import, for all of them (:func:`runs_as_source`):
    a module imported later cannot change what an earlier one was loaded as. A meta
    path finder by protocol (``find_spec``): ``importlib.abc`` would cost every process
    ~10-40 ms of imports (``importlib.resources``, ``tempfile``).
    """

    def __init__(self) -> None:
        self._source: frozenset[str] | None = None

    def find_spec(self, name: str, path=None, target: ModuleType | None = None):
        if name not in CORE_MODULES:
            return None
        if self._source is None:
            self._source = runs_as_source()
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
            return spec
        source = Path(spec.origin or "").with_name(name.rpartition(".")[2] + ".py")
        if name in self._source and source.exists():
            return importlib.util.spec_from_file_location(name, source)
        return spec


def install() -> None:
    """Put the core finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _CoreFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _CoreFinder())


def is_compiled(module: ModuleType) -> bool:
    """True when ``module`` was loaded from a compiled extension."""
    return isinstance(getattr(module, "__loader__", None),
                      importlib.machinery.ExtensionFileLoader)


def unbuilt() -> list[str]:
    """Core modules with a source and no compiled extension beside it (:func:`stale`)."""
    return stale()[0]


NOT_BUILT = ("fomav: note: the per-step core is not compiled here (no C compiler at install, "
             "or not built: make core); it runs as plain Python, slower")


def status() -> dict[str, bool]:
    """``module name -> compiled`` for every core module (imports them)."""
    return {name: is_compiled(importlib.import_module(name)) for name in CORE_MODULES}


def summary() -> str:
    """One line: how the core runs in this process."""
    st = status()
    n = sum(st.values())
    if n == len(st):
        return f"per-step core compiled ({n} modules)"
    why = f"{ENV_PURE} is set" if pure_python_forced() else "not built, or edited since"
    if n == 0:
        return f"per-step core runs as plain Python ({why})"
    plain = ", ".join(k for k, v in st.items() if not v)
    return f"per-step core compiled except {plain} ({why})"
