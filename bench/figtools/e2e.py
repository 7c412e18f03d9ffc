"""Interleaved ``fomav scenario run scenarios/paper-nominal.yaml --controller foritsm``
with the figure worker's phases timed (the monotonic clock, shared by the processes).

``python bench/figtools/e2e.py ROUNDS TREE [TREE ...]`` (each TREE on PYTHONPATH in
turn, a built tree: its flight runs from it). Per run, against the command's start:
wall, the flight, figures + report (report.md - metrics.json) and its share, the
warm-up's start, end and CPU, the job's sending and its drawing's start (after the
warm-up), the drawing's wall and CPU, what was left of the warm-up when the job was
sent, and the warm-up's CPU when it was dropped to nice 19; medians per tree.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HOOK = r'''
import json, os, sys, time
T0 = float(os.environ["E2E_T0"])


def note(k, a, b, cpu=None):
    with open(os.environ["E2E_OUT"], "a") as f:
        f.write(json.dumps({"k": k, "a": a - T0, "b": b - T0, "cpu": cpu}) + "\n")


import fomav.scenario.figworker as fw
warm, draw, send = fw._warm, fw._draw, fw.FigureWorker.plot_run


def timed_warm():
    a, c = time.monotonic(), time.thread_time()
    warm()
    note("warm", a, time.monotonic(), time.thread_time() - c)


def timed_draw(msg):
    a, c = time.monotonic(), time.process_time()
    files = draw(msg)
    note("draw", a, time.monotonic(), time.process_time() - c)
    return files


def timed_send(self, *a, **k):
    note("send", time.monotonic(), time.monotonic())
    return send(self, *a, **k)


fw._warm, fw._draw, fw.FigureWorker.plot_run = timed_warm, timed_draw, timed_send
if hasattr(fw, "_lowest_priority"):
    lower = fw._lowest_priority

    def timed_lower(tid):
        with open(f"/proc/self/task/{tid}/schedstat") as f:
            cpu = int(f.read().split()[0]) / 1e9
        note("quiet", time.monotonic(), time.monotonic(), cpu)
        lower(tid)

    fw._lowest_priority = timed_lower
from fomav.cli import main
code = main(sys.argv[1:])
sys.exit(code)
'''


def run(tree: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        notes = Path(tmp) / "notes.jsonl"
        t0 = time.monotonic()
        env = dict(os.environ, PYTHONPATH=tree, E2E_T0=repr(t0), E2E_OUT=str(notes))
        p = subprocess.run([sys.executable, "-c", HOOK, "scenario", "run",
                            f"{tree}/scenarios/paper-nominal.yaml", "--controller", "foritsm",
                            "--no-progress", "--out", str(out)], env=env, cwd=tree,
                           capture_output=True, text=True)
        wall = time.monotonic() - t0
        if p.returncode != 0:
            raise RuntimeError(p.stderr[-400:])
        rows = {}
        for line in notes.read_text().splitlines():
            d = json.loads(line)
            rows[d["k"]] = d
        fig = (out / "report.md").stat().st_mtime - (out / "metrics.json").stat().st_mtime
        doc = json.loads((out / "metrics.json").read_text())
        return {"wall": wall, "flight": doc["run"]["wall_time"], "figures": fig,
                "share": fig / wall,
                "warm_start": rows["warm"]["a"], "warm_end": rows["warm"]["b"],
                "warm_cpu": rows["warm"]["cpu"], "job": rows["draw"]["a"],
                "draw_wall": rows["draw"]["b"] - rows["draw"]["a"],
                "draw_cpu": rows["draw"]["cpu"], "send": rows["send"]["a"],
                "warm_left": max(0.0, rows["warm"]["b"] - rows["send"]["a"]),
                "cpu_at_quiet": rows.get("quiet", {}).get("cpu") or 0.0}


def main() -> None:
    rounds, trees = int(sys.argv[1]), sys.argv[2:]
    res: dict[str, list[dict]] = {t: [] for t in trees}
    for _ in range(rounds):
        for t in trees:
            try:
                res[t].append(run(t))
            except RuntimeError as e:
                print("failed", t, e, file=sys.stderr)
    print(f"load {os.getloadavg()[0]:.1f}; medians of {rounds} interleaved rounds")
    keys = list(next(iter(res.values()))[0])
    print(f"{'':12s}" + "".join(f"{k[:12]:>13s}" for k in keys))
    for t, rows in res.items():
        cells = "".join(f"{statistics.median(r[k] for r in rows):13.3f}" for k in keys)
        print(f"{Path(t).name[:12]:12s}" + cells)


main()
