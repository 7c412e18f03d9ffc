"""In-process closed loop: simulated seconds per wall second on the nominal scenario.

Physics at 1 kHz (RK4), control at 500 Hz and at 1000 Hz, for each controller,
measured side by side in one run (the machine is shared: compare ratios), then
a cProfile of the FORITSM run at 500 Hz summarised by area (plant, controller,
fractional operators, mixer/stack, loop and recording) and by function.

Before/after: ``BENCH_BASELINE=REV python -m bench inprocess`` (or
``python bench/bench_inprocess.py --baseline REV``) exports git revision REV
and measures it and the working tree alternately, each in a fresh process,
best of the rounds, and prints both with their ratio.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import os
import pstats
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from fomav.scenario.inprocess import run_in_process
from fomav.scenario.schema import Rates, load_scenario

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper-nominal.yaml"
HORIZON = 8.0  # simulated s per measurement
REPEATS = 2  # best of

AREAS = (  # (label, path fragment), first match wins
    ("plant (sim/)", "/sim/"),
    ("fractional operators", "/fomav/fractional/"),
    ("estimator (gyro derivative)", "/fomav/estimator/"),
    ("mixer + stack", "/fomav/control/mixer.py"),
    ("mixer + stack", "/fomav/control/stack.py"),
    ("controller", "/fomav/control/"),
    ("loop, reference, recording", "/fomav/scenario/"),
    ("frames", "/mavshared/"),
)


def realtime_factor(controller: str, control: int) -> float:
    """Best-of simulated/wall seconds for ``HORIZON`` s at ``control`` Hz."""
    s = dataclasses.replace(load_scenario(NOMINAL), rates=Rates(1000, control))
    best = 0.0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        run_in_process(s, controller=controller, duration=HORIZON)
        best = max(best, HORIZON / (time.perf_counter() - t0))
    return best


def profile_summary(controller: str = "foritsm", control: int = 500) -> None:
    """Where the time goes: tottime by area, and the top functions."""
    s = dataclasses.replace(load_scenario(NOMINAL), rates=Rates(1000, control))
    prof = cProfile.Profile()
    prof.enable()
    run_in_process(s, controller=controller, duration=HORIZON)
    prof.disable()
    stats = pstats.Stats(prof)
    total = sum(v[2] for v in stats.stats.values())
    areas: dict[str, float] = {}
    for (path, _, _), v in stats.stats.items():
        label = next((a for a, frag in AREAS if frag in path), "other (numpy, builtins)")
        areas[label] = areas.get(label, 0.0) + v[2]
    n_ctrl = HORIZON * control
    print(f"cProfile of {controller} at control {control} Hz ({HORIZON:g} s simulated; "
          "profiling inflates Python-call-heavy code):")
    for label, t in sorted(areas.items(), key=lambda kv: -kv[1]):
        print(f"  {label:<30} {100 * t / total:5.1f} %   {1e6 * t / n_ctrl:7.1f} µs/control step")
    print("  top functions by own time:")
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:12]
    for (path, line, fn), v in rows:
        short = "/".join(Path(path).parts[-2:]) if "/" in path else path
        print(f"    {100 * v[2] / total:5.1f} %  {v[1]:>8} calls  {fn} ({short}:{line})")


# One measurement in a fresh process whose imports come from ``root`` (a tree's top).
_CHILD = """
import dataclasses, sys, time
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.schema import Rates, load_scenario
a = sys.argv[1:]
controller, control, horizon, repeats = a[0], int(a[1]), float(a[2]), int(a[3])
s = dataclasses.replace(load_scenario("scenarios/paper-nominal.yaml"), rates=Rates(1000, control))
best = 0.0
for _ in range(repeats):
    t0 = time.perf_counter()
    run_in_process(s, controller=controller, duration=horizon)
    best = max(best, horizon / (time.perf_counter() - t0))
print(best)
"""
CONFIGS = tuple((c, r) for c in ("foritsm", "feng2014", "pid") for r in (500, 1000))
ROUNDS = 3  # baseline and working tree alternate, best of the rounds


def _export(rev: str, into: Path) -> Path:
    """The tree of git revision ``rev`` unpacked under ``into``, its compiled core built.

    A revision with a compiled core (``mavshared/compiled.py``) is built in place, as
    ``make core`` does, so that it is measured as its users run it, not as plain Python.
    """
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev],
                         check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        if hasattr(tarfile, "data_filter"):  # Python >= 3.11.4
            t.extractall(into, filter="data")
        else:
            t.extractall(into)
    if (into / "mavshared" / "compiled.py").exists():
        print(f"building the compiled core of {rev} ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=into,
                       env=dict(os.environ, PYTHONWARNINGS="ignore"), check=True,
                       capture_output=True)
    byte_compile(into)
    return into


def byte_compile(root: Path) -> None:
    """Write the bytecode of ``root``'s packages, as a user's first run (or ``make core``)
    does: where ``PYTHONDONTWRITEBYTECODE`` is set (as on this machine), every process of a
    tree without it would compile each module it imports anew, and the start-up measured
    would be the compiler's."""
    packages = [str(root / p) for p in ("fomav", "sim", "mavshared", "bench")
                if (root / p).is_dir()]
    subprocess.run([sys.executable, "-m", "compileall", "-q", *packages], check=True,
                   capture_output=True)


def _child_factor(root: Path, controller: str, control: int) -> float:
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", _CHILD, controller, str(control), str(HORIZON),
                          str(REPEATS)], cwd=root, env=env, check=True, capture_output=True,
                         text=True).stdout
    return float(out.split()[-1])


def compare(rev: str) -> None:
    """Baseline ``rev`` against the working tree, alternating, in fresh processes."""
    with tempfile.TemporaryDirectory() as tmp:
        base = _export(rev, Path(tmp))
        best = {(tree, cfg): 0.0 for tree in ("base", "work") for cfg in CONFIGS}
        for _ in range(ROUNDS):
            for cfg in CONFIGS:
                for tree, root in (("base", base), ("work", ROOT)):
                    best[tree, cfg] = max(best[tree, cfg], _child_factor(root, *cfg))
    print(f"side by side, {rev} vs working tree, nominal scenario, physics 1000 Hz, "
          f"{HORIZON:g} s simulated, best of {ROUNDS} x {REPEATS} alternating runs, each tree "
          "in a fresh process: simulated s per wall s")
    for controller in ("foritsm", "feng2014", "pid"):
        cells = []
        for control in (500, 1000):
            b, w = best["base", (controller, control)], best["work", (controller, control)]
            cells.append(f"control {control:4d} Hz: {b:5.1f}x -> {w:5.1f}x ({w / b:.2f})")
        print(f"  {controller:<9} " + "   ".join(cells))


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE")
    if rev:
        compare(rev)
        return
    print(f"in-process loop, nominal scenario, physics 1000 Hz, {HORIZON:g} s simulated, "
          f"best of {REPEATS}: simulated s per wall s (target >= 15x)")
    for controller in ("foritsm", "feng2014", "pid"):
        r500 = realtime_factor(controller, 500)
        r1000 = realtime_factor(controller, 1000)
        print(f"  {controller:<9} control 500 Hz: {r500:5.1f}x   control 1000 Hz: {r1000:5.1f}x"
              f"   (ratio {r500 / r1000:.2f})")
    profile_summary()


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--baseline", metavar="REV", help="compare git revision REV with the "
                    "working tree, side by side")
    args = ap.parse_args()
    if args.baseline:
        os.environ["BENCH_BASELINE"] = args.baseline
    main()
