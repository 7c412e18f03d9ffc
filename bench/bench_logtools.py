"""The log tools on one flight's log, the working tree against a baseline, side by side.

``python -m bench logtools`` (``BENCH_BASELINE=REV``, default :data:`DEFAULT_BASELINE`, the
last commit before the reader opened finished logs from their summary; ``BENCH_ROUNDS=N``,
default 3): the nominal scenario flown once by the working tree (``--no-plots``) writes
the log; then each command runs from each tree in a fresh process, alternating, and its
wall time (command to exit) is printed as medians and their ratio:

* ``fomav log info LOG``;
* ``fomav log export LOG --csv`` (every topic) and ``--topic /events`` (a rare one);
* ``fomav log plot LOG``.

docs/log.md ("Reading") quotes it.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.bench_inprocess import _export

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "7b57d75"


def _env(root: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(root), MPLBACKEND="Agg")
    env.pop("FOMAV_PURE_PYTHON", None)
    return env


def _wall(root: Path, *args: str) -> float:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "fomav", *args], cwd=root, env=_env(root),
                         capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"fomav {' '.join(args)} in {root}: {out.stderr.strip()[-300:]}")
    return wall


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE", DEFAULT_BASELINE)
    rounds = int(os.environ.get("BENCH_ROUNDS", "3"))
    with tempfile.TemporaryDirectory(prefix="bench-logtools-") as tmp:
        t = Path(tmp)
        base = _export(rev, t / "baseline")
        _wall(ROOT, "scenario", "run", "scenarios/paper-nominal.yaml", "--controller",
              "foritsm", "--no-plots", "--out", str(t / "run"))
        log = str(t / "run" / "flight.mcap")
        commands = {
            "log info": ("log", "info", log),
            "log export --csv (every topic)": ("log", "export", log, "--csv", "--out"),
            "log export --csv --topic /events": ("log", "export", log, "--csv", "--topic",
                                                 "/events", "--out"),
            "log plot": ("log", "plot", log, "--out"),
        }
        print(f"log tools on the nominal flight's log, working tree against {rev}, "
              f"{rounds} alternating rounds (median wall, command to exit)")
        for name, args in commands.items():
            walls: dict[str, list[float]] = {"base": [], "work": []}
            for i in range(rounds):
                for tree, root in (("base", base), ("work", ROOT)):
                    extra = (str(t / f"out-{tree}-{i}-{len(walls[tree])}"),) \
                        if args[-1] == "--out" else ()
                    walls[tree].append(_wall(root, *args, *extra))
            b, w = statistics.median(walls["base"]), statistics.median(walls["work"])
            print(f"  {name:36s} {rev}: {b:6.3f} s   now: {w:6.3f} s   {b / w:5.2f}x faster",
                  flush=True)


if __name__ == "__main__":
    main()
