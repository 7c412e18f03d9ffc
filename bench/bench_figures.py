"""A scenario run end to end: start-up of the pair, figures and report, command to exit.

``python -m bench figures`` measures the working tree; ``BENCH_BASELINE=REV python -m
bench figures`` (or ``python bench/bench_figures.py --baseline REV``) exports git
revision REV and alternates the two trees, each in fresh processes, round after
round (``BENCH_ROUNDS``, default 3), and prints medians with their ratios:

* **start-up**: :class:`~fomav.scenario.sitl_runner.Pair` as ``run_sitl`` configures it
  for ``paper-nominal.yaml``, spawn of both processes to both ready
  (``sim: ready``, ``fc: sim link up``);
* **run**: ``fomav scenario run scenarios/paper-nominal.yaml --controller foritsm``
  (SITL pair, log, figures, report), command to exit; **after the flight**: exit minus
  the last write of the flight log (the FC's writer finishes it as the pair ends);
  **figures + report**: ``report.md`` written minus ``metrics.json`` written, and its
  share of the command's wall time (target at most 15 %);
* **what the figures add**: the command's wall time minus that of the same command with
  ``--no-plots`` in the same round, and its share of the command: the figures are drawn
  beside the flight log's build, which the command waits for last, so their own wall
  time is not all time the command takes longer.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "scenarios/paper-nominal.yaml"

_STARTUP = """
import sys, tempfile, time
from pathlib import Path
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import PROGRESS_EVERY, Pair, PairConfig
sc = load_scenario(sys.argv[1])
with tempfile.TemporaryDirectory() as d:
    tmp = Path(d)
    cfg = PairConfig(scenario=sc.source, rate=sc.rates.control, duration=sc.duration,
                     controller="foritsm", sim_record=tmp / "sim.npz", fc_record=tmp / "fc.npz",
                     echo=False, sim_extra=["--physics-rate", str(sc.rates.physics),
                                            "--no-ground"],
                     fc_extra=["--quiet", "--progress", repr(PROGRESS_EVERY)],
                     log=tmp / "flight.mcap")
    pair = Pair(cfg)
    t0 = time.perf_counter()
    pair.start()
    print(time.perf_counter() - t0)
    pair.stop()
"""


def _env(root: Path) -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(root))


def startup(root: Path) -> float:
    """Seconds from spawning the pair to both ready, in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _STARTUP, str(root / SCENARIO)], cwd=root,
                         env=_env(root), check=True, capture_output=True, text=True).stdout
    return float(out.split()[-1])


def scenario_run(root: Path, plots: bool = True) -> dict[str, float]:
    """One ``fomav scenario run`` of the nominal scenario: wall, after the flight, figures
    (``plots=False``: ``--no-plots``, the wall only)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0 = time.time()
        p = subprocess.run([sys.executable, "-m", "fomav", "scenario", "run",
                            str(root / SCENARIO), "--controller", "foritsm", "--no-progress",
                            "--out", str(out), *([] if plots else ["--no-plots"])], cwd=root,
                           env=_env(root), capture_output=True, text=True)
        t1 = time.time()
        if p.returncode != 0:
            raise RuntimeError(f"{root}: exit {p.returncode}: {p.stderr.strip()[-500:]}")
        if not plots:
            return {"wall_noplots": t1 - t0}
        doc = json.loads((out / "metrics.json").read_text())
        figures = (out / "report.md").stat().st_mtime - (out / "metrics.json").stat().st_mtime
        return {"wall": t1 - t0, "flight": doc["run"]["wall_time"],
                "after": t1 - (out / "flight.mcap").stat().st_mtime, "figures": figures,
                "share": figures / (t1 - t0)}


def _round(root: Path, tries: int = 2) -> dict[str, float] | None:
    """Start-up and one run; a failed run (on a loaded machine the pair can stall: a
    start-up timeout, a controller declared lost) is tried again, then left out."""
    for _ in range(tries):
        try:
            row = {"startup": startup(root), **scenario_run(root),
                   **scenario_run(root, plots=False)}
            row["added"] = row["wall"] - row["wall_noplots"]
            row["added_share"] = row["added"] / row["wall"]
            return row
        except RuntimeError as exc:
            print(f"bench figures: a run failed: {str(exc)[-300:]}", file=sys.stderr)
    return None


def _export(rev: str, into: Path) -> Path:
    from bench.bench_inprocess import _export as export

    return export(rev, into)


def _report(rows: dict[str, list[dict[str, float]]], rev: str | None) -> None:
    def med(tree: str, key: str) -> float:
        return statistics.median(r[key] for r in rows[tree])

    if not all(rows.values()):
        print("bench figures: no complete round to report")
        return
    n = {tree: len(r) for tree, r in rows.items()}
    print(f"{SCENARIO}, FORITSM, medians of alternating rounds (fresh processes; rounds {n}, "
          f"load average {os.getloadavg()[0]:.1f}):")
    for key, label, unit in (("startup", "pair start-up, spawn to both ready", "s"),
                             ("wall", "scenario run, command to exit", "s"),
                             ("flight", "  the pair's flight (run.wall_time)", "s"),
                             ("after", "  after the flight (log closed to exit)", "s"),
                             ("figures", "  figures + report (metrics.json to report.md)", "s"),
                             ("share", "  figures + report share of the command", ""),
                             ("wall_noplots", "the same --no-plots, command to exit", "s"),
                             ("added", "  what the figures add (each round's difference)", "s"),
                             ("added_share", "  ... share of the command", "")):
        w = med("work", key)
        if rev is None:
            print(f"  {label:<48} {w:8.3f} {unit}")
            continue
        b = med("base", key)
        ratio = f"(ratio {w / b:.2f})" if b else ""
        print(f"  {label:<48} {rev}: {b:8.3f} {unit}  work: {w:8.3f} {unit}  {ratio}")
    spread = [round(r["startup"], 3) for r in rows["work"]]
    print(f"  start-up, each round (work): {spread}")


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE")
    rounds = int(os.environ.get("BENCH_ROUNDS", "3"))
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"work": ROOT}
        if rev:
            trees = {"base": _export(rev, Path(tmp)), "work": ROOT}
        rows: dict[str, list[dict[str, float]]] = {t: [] for t in trees}
        for _ in range(rounds):
            for tree, root in trees.items():
                row = _round(root)
                if row is not None:
                    rows[tree].append(row)
    _report(rows, rev)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--baseline", metavar="REV", help="alternate git revision REV with the "
                    "working tree")
    args = ap.parse_args()
    if args.baseline:
        os.environ["BENCH_BASELINE"] = args.baseline
    sys.path.insert(0, str(ROOT))
    main()
