"""The simulator's own work per lockstep step, counted in instructions.

``python -m bench simstep`` (``BENCH_BASELINE=REV``, default 2f9d6c9;
``BENCH_TREES=DIR[:DIR]`` adds checked-out, built trees): a live lockstep pair
of the nominal scenario, the FC in this process (the working tree's), the sim
a child of each tree under ``valgrind --tool=callgrind``, steps 500 to 2500:

* ``answer -> sensors``: what the FC waits for, from the actuator datagram's
  handling (its decode, the integration, the snapshot, the sensor models, the
  HIL_SENSOR encode) to the HIL_SENSOR send (callgrind collects between two
  client-request toggles: bench.bench_fcstep.build_toggle);
* ``whole step``: everything the sim runs in those steps, its waiting (``--spin-us
  0``: a blocking poll) and the truth datagram built after the sensors included;
  the receives that find nothing raise in Python (~3 k instructions each) and how
  many there are depends on the timing, so this figure moves by a few k.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.bench_fcstep import build_toggle
from bench.bench_inprocess import _export

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "paper-nominal.yaml"
BASELINE = "2f9d6c9"
FIRST, LAST = 500, 2500  # the steps counted
SECONDS = 5.2

# The sim child: callgrind's collection toggled by step (whole) or by the step's path.
_SIM = r"""
import os, sys
sys.path.insert(0, os.environ["SIMSTEP_TOGGLE"])
from fcstep_toggle import toggle
first, last, mode = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
import sim.server as ss
k_now = [0]
advance = ss.SimServer._advance
def _advance(self, k, motors):
    k_now[0] = k
    if mode == "whole" and k in (first, last):
        toggle()
    advance(self, k, motors)
ss.SimServer._advance = _advance
if mode == "path":
    on = [False]
    handle, send = ss.SimServer._handle, ss.SimServer._send
    def _handle(self, data, addr):
        if first <= k_now[0] < last and not on[0]:
            toggle()
            on[0] = True
        handle(self, data, addr)
    def _send(self, data):
        send(self, data)
        if on[0] and data[7] == 107:  # the HIL_SENSOR datagram
            toggle()
            on[0] = False
    ss.SimServer._handle, ss.SimServer._send = _handle, _send
from sim.cli import main
sys.exit(main(sys.argv[4:]))
"""


def count(root: Path, mode: str, toggle: Path, tmp: Path) -> float:
    """k instructions a step of the sim of tree ``root`` (``mode``: ``path`` or ``whole``)."""
    from fomav.fc.process import FcOptions, FlightController
    from fomav.scenario.schema import load_scenario
    from fomav.scenario.sitl_runner import _sim_endpoint

    out = tmp / f"sim-{mode}.cg"
    host, port = _sim_endpoint("127.0.0.1:0")
    env = dict(os.environ, PYTHONPATH=str(root), SIMSTEP_TOGGLE=str(toggle))
    sim = subprocess.Popen(
        ["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--callgrind-out-file={out}",
         sys.executable, "-c", _SIM, str(FIRST), str(LAST), mode, "--bind", f"{host}:{port}",
         "--quiet", "--spin-us", "0", "--scenario", str(NOMINAL), "--duration", repr(SECONDS)],
        cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        fc = FlightController(FcOptions(sim=(host, port), scenario=load_scenario(NOMINAL),
                                        quiet=True, duration=SECONDS, wait_sim=60,
                                        sim_timeout=20))
        fc.run()
    finally:
        sim.wait(120)
    for line in out.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1]) / (LAST - FIRST) / 1000
    raise RuntimeError("no callgrind summary")


def main() -> None:
    rev = os.environ.get("BENCH_BASELINE", BASELINE)
    if shutil.which("valgrind") is None:
        print("  n/a (needs valgrind)")
        return
    with tempfile.TemporaryDirectory(prefix="bench-simstep-") as t:
        tmp = Path(t)
        toggle = build_toggle(tmp)
        if toggle is None:
            print("  n/a (needs valgrind's callgrind.h and a C compiler)")
            return
        trees = {rev: _export(rev, tmp / "baseline"), "working tree": REPO}
        for extra in filter(None, os.environ.get("BENCH_TREES", "").split(":")):
            trees[extra] = Path(extra)
        print(f"the sim's lockstep step, steps {FIRST}-{LAST} of the nominal flight "
              "(k instructions a step):")
        for mode, what in (("path", "answer -> sensors"), ("whole", "whole step")):
            for name, root in trees.items():
                try:
                    figure = f"{count(root, mode, toggle, tmp):8.1f} k"
                except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
                    figure = f"n/a ({str(exc)[-80:]})"
                print(f"  {what:18s} {name:28s} {figure}", flush=True)
