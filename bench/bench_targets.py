"""The speed targets of the compiled core, each beside the baseline measured in the same run.

Every figure is measured for the working tree and for ``BENCH_BASELINE`` (git
revision, default :data:`DEFAULT_BASELINE`, the last commit before the core was
compiled), alternating A, B, A, B in fresh processes, so that the machine's
load falls on both alike; the ratio is the claim, the seconds are context.

1. ``fomav scenario run scenarios/paper-nominal.yaml --controller foritsm``
   (SITL pair, flight log, figures, report), command to exit;
2. the same with ``--in-process --no-plots``;
3. the pair's flight with its log against the same flight ``--no-log``
   (``run.wall_time`` of ``--json``);
4. the lockstep step against the messages-only stage of ``bench sitl``'s
   decomposition (p50 of the live step);
5. the pair's start-up, spawn to both ready;
6. the FC clock's deadline misses in a 10 s real-time flight with its log.

``python -m bench targets`` (``BENCH_BASELINE=REV`` to change the baseline,
``BENCH_ROUNDS=N`` the rounds, default 3; ``BENCH_ONLY=startup,realtime_misses`` some of
the measures by function name). docs/performance.md quotes it.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench.bench_inprocess import _export

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "2f9d6c9"
NOMINAL = "scenarios/paper-nominal.yaml"


def _env(root: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(root))
    env.pop("FOMAV_PURE_PYTHON", None)
    return env


def _fomav(root: Path, *args: str) -> tuple[float, str]:
    """Wall seconds of ``fomav ARGS`` run from tree ``root``, and its stdout."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "fomav", *args], cwd=root, env=_env(root),
                         capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    if out.returncode not in (0, 1):  # 1: a criterion failed, the run itself is complete
        raise RuntimeError(f"fomav {' '.join(args)} in {root}: exit {out.returncode}: "
                           f"{out.stderr.strip()[-400:]}")
    return wall, out.stdout


def scenario_run(root: Path) -> float:
    return _fomav(root, "scenario", "run", NOMINAL, "--controller", "foritsm")[0]


def in_process(root: Path) -> float:
    return _fomav(root, "scenario", "run", NOMINAL, "--controller", "foritsm", "--in-process",
                  "--no-plots")[0]


def _flight_wall(root: Path, *extra: str) -> float:
    _, out = _fomav(root, "scenario", "run", NOMINAL, "--controller", "foritsm", "--no-plots",
                    "--json", *extra)
    doc = json.loads(out[out.index("{"):])
    run = doc["runs"][0] if "runs" in doc else doc
    return float(run["run"]["wall_time"])


def log_ratio(root: Path) -> float:
    """The pair's flight with its log over the same flight without (one pair each)."""
    return _flight_wall(root) / _flight_wall(root, "--no-log")


_DECOMPOSITION = ("import json; from bench.bench_sitl import decomposition; "
                  "print(json.dumps(decomposition()))")


def _python_json(root: Path, code: str, timeout: float) -> Any:
    """The JSON that ``python -c code``, run from tree ``root``, prints last."""
    out = subprocess.run([sys.executable, "-c", code], cwd=root, env=_env(root),
                         capture_output=True, text=True, timeout=timeout, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def step_ratio(root: Path) -> float:
    """The live lockstep step over the pair's messages-only stage."""
    stages = _python_json(root, _DECOMPOSITION, 600)
    return stages[-1][1] / stages[0][1]


_STARTUP = """
import time
from pathlib import Path
from fomav.scenario.sitl_runner import Pair, PairConfig
t0 = time.perf_counter()
with Pair(PairConfig(scenario=Path("scenarios/paper-nominal.yaml"), duration=0.5,
                     echo=False)):  # entering starts the pair
    print(time.perf_counter() - t0)
"""


def startup(root: Path) -> float:
    """Spawn to both processes ready (the sim bound, the FC's link up), one pair."""
    out = subprocess.run([sys.executable, "-c", _STARTUP], cwd=root, env=_env(root),
                         capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip()[-400:])
    return float(out.stdout.split()[-1])


_REALTIME = """
import json, tempfile
from pathlib import Path
from bench.bench_sitl import realtime
with tempfile.TemporaryDirectory() as tmp:
    c = realtime(10.0, Path(tmp), log=True)
print(json.dumps(c))
"""


def realtime_misses(root: Path) -> float:
    """Deadline misses of the FC's 500 Hz clock over a 10 s real-time flight with its log
    (``fomav sitl --realtime`` defaults: the real-time mode's guarantee, before and after)."""
    return float(_python_json(root, _REALTIME, 300)["misses"])


MEASURES: tuple[tuple[str, Callable[[Path], float], str, str], ...] = (
    ("scenario run, defaults (s)", scenario_run, "speed-up", ">= 4x"),
    ("scenario run --in-process --no-plots (s)", in_process, "speed-up", ">= 5x"),
    ("flight with log / --no-log", log_ratio, "value", "<= 1.10"),
    ("lockstep step / messages-only stage", step_ratio, "value", "<= 2"),
    ("pair start-up, spawn to ready (s)", startup, "value", "<= 0.3 s"),
    ("real time 10 s with log: deadline misses of 5000", realtime_misses, "value",
     "no more than before"),
)


def _measure(fn: Callable[[Path], float], root: Path) -> float | None:
    try:
        return fn(root)
    except Exception as exc:  # noqa: BLE001 (a baseline may lack what a measure needs)
        print(f"    ({fn.__name__} in {root.name}: {exc})", file=sys.stderr)
        return None


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE", DEFAULT_BASELINE)
    rounds = int(os.environ.get("BENCH_ROUNDS", "3"))
    with tempfile.TemporaryDirectory(prefix="bench-targets-") as tmp:
        base = _export(rev, Path(tmp) / "baseline")
        print(f"targets, working tree against {rev}, {rounds} alternating rounds each "
              f"(median; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
        only = [x for x in os.environ.get("BENCH_ONLY", "").split(",") if x]
        for name, fn, kind, target in MEASURES:
            if only and fn.__name__ not in only:
                continue
            figures: dict[str, list[float]] = {"base": [], "work": []}
            paired: list[float] = []  # each round's own ratio: its two runs back to back
            for _ in range(rounds):
                got = {}
                for tree, root in (("base", base), ("work", ROOT)):
                    v = got[tree] = _measure(fn, root)
                    if v is not None:
                        figures[tree].append(v)
                if got["base"] is not None and got["work"]:
                    paired.append(got["base"] / got["work"])
            b = statistics.median(figures["base"]) if figures["base"] else float("nan")
            w = statistics.median(figures["work"]) if figures["work"] else float("nan")
            if kind == "speed-up":
                by_round = statistics.median(paired) if paired else float("nan")
                verdict = (f"{b / w:5.2f}x faster (target {target}); the rounds' own ratios: "
                           f"median {by_round:.2f}x")
            else:
                verdict = f"(target {target})"
            print(f"  {name:44s} {rev}: {b:7.3f}   now: {w:7.3f}   {verdict}", flush=True)
            print(f"    rounds {rev}: {', '.join(f'{v:.3g}' for v in figures['base'])}; now: "
                  f"{', '.join(f'{v:.3g}' for v in figures['work'])}", flush=True)


if __name__ == "__main__":
    main()
