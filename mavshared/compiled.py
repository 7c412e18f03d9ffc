"""Which modules of the per-step core run compiled, and the switch to run them as Python.

The per-step core (``CORE_MODULES``) is plain, type-annotated Python that
Cython compiles in pure-Python mode when fomav is installed (``setup.py``):
each algorithm has one source, and that source also runs unchanged as
Python. Python's import system prefers the compiled extension beside a
``.py``; this module's finder overrides that choice in two cases:

* ``FOMAV_PURE_PYTHON=1`` in the environment: every core module is imported
  from its ``.py`` (tests compare the two; a debugger can step through it);
* the ``.py`` is newer than its compiled extension (edited since the last
  build): the source runs, so an edit is never shadowed by stale machine
  code. ``make`` rebuilds what is stale;
* a core module it cimports (``cython.cimports.<module>`` in its source: C-level
  calls declared in that module's ``.pxd``) runs as source: a compiled module
  cannot call into a module that is not compiled.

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
)


def pure_python_forced() -> bool:
    """True when the environment asks for the core as plain Python."""
    return os.environ.get(ENV_PURE, "") not in ("", "0")


_CIMPORT = re.compile(r"cython\.cimports\.([\w.]+)")


class _CoreFinder:
    """Finds a core module's compiled extension, or its source where that must win.

    A meta path finder by protocol (``find_spec``): ``importlib.abc`` would cost
    every process ~10-40 ms of imports (``importlib.resources``, ``tempfile``).
    """

    def __init__(self, pure: bool) -> None:
        self.pure = pure
        self._source: dict[str, bool] = {}  # module -> runs as source

    def find_spec(self, name: str, path=None, target: ModuleType | None = None):
        if name not in CORE_MODULES:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
            return spec
        source = Path(spec.origin or "").with_name(name.rpartition(".")[2] + ".py")
        if source.exists() and self._runs_as_source(name, spec, source):
            return importlib.util.spec_from_file_location(name, source)
        return spec

    def _runs_as_source(self, name: str, spec, source: Path) -> bool:
        known = self._source.get(name)
        if known is not None:
            return known
        self._source[name] = False  # a cycle of cimports decides nothing
        own = self.pure or source.stat().st_mtime > Path(spec.origin or "").stat().st_mtime
        deps = {m for m in _CIMPORT.findall(source.read_text(encoding="utf-8"))
                if m in CORE_MODULES and m != name}
        result = own or any(self._dep_runs_as_source(m) for m in sorted(deps))
        self._source[name] = result
        return result

    def _dep_runs_as_source(self, name: str) -> bool:
        spec = importlib.machinery.PathFinder.find_spec(
            name, _parent_path(name))
        if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
            return True  # not built: its source runs
        source = Path(spec.origin or "").with_name(name.rpartition(".")[2] + ".py")
        return source.exists() and self._runs_as_source(name, spec, source)


def _parent_path(name: str) -> list[str] | None:
    """The package ``__path__`` a submodule ``name`` is found on (None: top level)."""
    parent = name.rpartition(".")[0]
    if not parent:
        return None
    return list(importlib.import_module(parent).__path__)


def install() -> None:
    """Put the core finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _CoreFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _CoreFinder(pure_python_forced()))


def is_compiled(module: ModuleType) -> bool:
    """True when ``module`` was loaded from a compiled extension."""
    return isinstance(getattr(module, "__loader__", None),
                      importlib.machinery.ExtensionFileLoader)


def unbuilt() -> list[str]:
    """Core modules with no compiled extension beside their source (nothing is imported)."""
    out = []
    for name in CORE_MODULES:
        pkg, _, leaf = name.rpartition(".")
        spec = importlib.util.find_spec(pkg)
        folders = list(spec.submodule_search_locations or []) if spec else []
        if not any(Path(f, leaf + suffix).exists() for f in folders
                   for suffix in importlib.machinery.EXTENSION_SUFFIXES):
            out.append(name)
    return out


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
