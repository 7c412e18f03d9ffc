"""CPU of the worker's two drawing processes for the nominal run's figures (after a warm-up).

python notes-figs/drawsplit.py RESULT.pkl OUTDIR [--warm-only]  (PYTHONPATH=<tree>): one JSON line with
the worker's own CPU, its helper's (children's CPU after the wait), and the longer.
"""
import json, os, pickle, sys, time
from fomav.scenario import figworker as fw
warm = fw._warm_quietly if hasattr(fw, "_lowest_priority") else fw._warm
warm()
r = pickle.load(open(sys.argv[1], "rb"))
from fomav.scenario import plots
data = plots.figure_data(r)
if "--warm-only" in sys.argv:
    sys.exit(0)
t0, c0, k0 = time.perf_counter(), time.process_time(), os.times()
fw._draw(("run", data, sys.argv[2]))
k1 = os.times()
own = time.process_time() - c0
helper = (k1.children_user + k1.children_system) - (k0.children_user + k0.children_system)
print(json.dumps({"own": round(own, 3), "helper": round(helper, 3), "longer": round(max(own, helper), 3),
                  "sum": round(own + helper, 3), "wall": round(time.perf_counter() - t0, 3)}))
