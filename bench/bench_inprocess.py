"""In-process closed loop: simulated seconds per wall second on the nominal scenario.

Physics at 1 kHz (RK4), control at 500 Hz and at 1000 Hz, for each controller,
measured side by side in one run (the machine is shared: compare ratios), then
a cProfile of the FORITSM run at 500 Hz summarised by area (plant, controller,
fractional operators, mixer/stack, loop and recording) and by function.
"""

from __future__ import annotations

import cProfile
import dataclasses
import pstats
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


def main() -> None:
    print(f"in-process loop, nominal scenario, physics 1000 Hz, {HORIZON:g} s simulated, "
          f"best of {REPEATS}: simulated s per wall s (target >= 15x)")
    for controller in ("foritsm", "feng2014", "pid"):
        r500 = realtime_factor(controller, 500)
        r1000 = realtime_factor(controller, 1000)
        print(f"  {controller:<9} control 500 Hz: {r500:5.1f}x   control 1000 Hz: {r1000:5.1f}x"
              f"   (ratio {r500 / r1000:.2f})")
    profile_summary()


if __name__ == "__main__":
    main()
