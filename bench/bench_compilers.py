"""Which compiler for the per-step core: Cython, mypyc and numba on the same kernel.

One RK4 step of eq. (49) (``bench/kernels/rk4_eq49.py``, plain annotated
Python) is built by each tool present, then measured in fresh processes, the
tools alternating: the cost of a call from Python (how the per-step core is
called), 10,000 steps inside one call (a whole stage compiled as one), the
time to import the tool and the built module (a run starts two processes, the
suite hundreds), the first call (numba compiles or loads its cache there) and
the build time. The production module sim/model.py, built by ``make core``,
is measured beside them. docs/performance.md quotes the figures.

``python -m bench compilers``; a tool that is not installed is skipped with
a line (``pip install mypy numba`` adds the other two; Cython is a dependency).
"""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL = ROOT / "bench" / "kernels" / "rk4_eq49.py"
ROUNDS = 3

# Measured in a fresh process: import (tool + module), first call, per call, per step.
_PROBE = r"""
import json, sys, time
t0 = time.perf_counter()
kind, where = sys.argv[1], sys.argv[2]
sys.path.insert(0, where)
if kind == "numba":
    from numba import njit
    import rk4_eq49 as k
    k.acc = njit(cache=True)(k.acc); k.rk4 = njit(cache=True)(k.rk4)
    k.steps = njit(cache=True)(k.steps)
elif kind == "model":
    import sim.model as k
else:
    import rk4_eq49 as k
t_import = time.perf_counter() - t0
c = (0.0, 0.0, 0.0, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2, 80.0, 80.0, 45.0, 0.5, 0.5, 0.5, 2.0, 9.81)
s = (0.0,) * 12
u = (4.77, 0.001, -0.002, 0.0005, 10.0)
if kind == "model":
    from sim.vehicle import load_vehicle
    e = k.Eq49(load_vehicle())
    st = [0.0] * 12
    call = lambda: e.rk4(st, 0.001, u, u, u)
    many = None
else:
    call = lambda: k.rk4(s, 0.001, u, c)
    many = lambda: k.steps(10000, s, u, c)
t1 = time.perf_counter(); call(); t_first = time.perf_counter() - t1
best = 1e9
for _ in range(5):
    t1 = time.perf_counter()
    for _ in range(20000):
        call()
    best = min(best, (time.perf_counter() - t1) / 20000)
inner = None
if many is not None:
    many()
    inner = 1e9
    for _ in range(5):
        t1 = time.perf_counter(); many(); inner = min(inner, (time.perf_counter() - t1) / 10000)
print(json.dumps({"import": t_import, "first": t_first, "call": best, "inner": inner}))
"""


def _build(kind: str, tmp: Path) -> tuple[Path, float] | None:
    """Build the kernel with tool ``kind`` in its own folder: (folder, build seconds)."""
    where = tmp / kind
    where.mkdir()
    shutil.copy(KERNEL, where / KERNEL.name)
    t0 = time.perf_counter()
    if kind == "cython":
        cmd = [sys.executable, "-m", "Cython.Build.Cythonize", "-3", "-i", "-q", KERNEL.name]
    elif kind == "mypyc":
        if shutil.which("mypyc") is None and not _importable("mypyc"):
            return None
        cmd = [sys.executable, "-m", "mypyc", KERNEL.name]
    elif kind == "numba":
        if not _importable("numba"):
            return None
        cmd = [sys.executable, "-c", _PROBE, "numba", str(where)]  # compiles and caches
    else:
        return where, 0.0
    out = subprocess.run(cmd, cwd=where, capture_output=True, text=True)
    if out.returncode != 0:
        print(f"  {kind}: build failed: {out.stderr.strip()[-300:]}")
        return None
    return where, time.perf_counter() - t0


def _importable(name: str) -> bool:
    return subprocess.run([sys.executable, "-c", f"import {name}"],
                          capture_output=True).returncode == 0


def _probe(kind: str, where: Path) -> dict[str, float | None]:
    env_root = str(ROOT) if kind == "model" else str(where)
    out = subprocess.run([sys.executable, "-c", _PROBE, kind, env_root], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-compilers-") as d:
        tmp = Path(d)
        built: dict[str, tuple[Path, float]] = {}
        for kind in ("python", "cython", "mypyc", "numba"):
            b = _build(kind, tmp)
            if b is None:
                print(f"  {kind}: not installed here, skipped")
            else:
                built[kind] = b
        built["model"] = (ROOT, float("nan"))
        runs: dict[str, list[dict[str, float | None]]] = {k: [] for k in built}
        for _ in range(ROUNDS):
            for kind, (where, _) in built.items():
                runs[kind].append(_probe(kind, where))
        print(f"eq. (49) RK4 step, fresh processes, median of {ROUNDS} alternating rounds:")
        print(f"  {'tool':28s} {'call':>9s} {'in-loop':>9s} {'import':>9s} {'1st call':>9s} "
              f"{'build':>8s}")
        label = {"python": "interpreter", "cython": "Cython (plain annotations)",
                 "mypyc": "mypyc", "numba": "numba njit(cache)",
                 "model": "sim/model.py (make core)"}
        for kind, rs in runs.items():
            def med(key: str, rs: list = rs) -> float:
                vals = [r[key] for r in rs if r[key] is not None]
                return statistics.median(vals) if vals else float("nan")
            print(f"  {label[kind]:28s} {med('call') * 1e6:7.2f}us {med('inner') * 1e6:7.2f}us "
                  f"{med('import') * 1e3:7.1f}ms {med('first') * 1e3:7.2f}ms "
                  f"{built[kind][1]:7.1f}s")


if __name__ == "__main__":
    main()
