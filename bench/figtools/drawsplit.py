"""CPU of the worker's two drawing processes for a run's figures, after a warm-up.

``python bench/figtools/drawsplit.py RESULT.pkl OUTDIR [--warm-only]`` with the tree on
``PYTHONPATH``: one JSON line with the worker's own CPU, its helper's (the children's
CPU after the wait), the longer and the sum.
"""

import json
import os
import pickle
import sys
import time

from fomav.scenario import figworker as fw
from fomav.scenario import plots

warm = fw._warm_frozen if hasattr(fw, "_lowest_priority") else fw._warm
warm()
with open(sys.argv[1], "rb") as f:
    data = plots.figure_data(pickle.load(f))
if "--warm-only" in sys.argv:
    sys.exit(0)
t0, c0, k0 = time.perf_counter(), time.process_time(), os.times()
fw._draw(("run", data, sys.argv[2]))
k1 = os.times()
own = time.process_time() - c0
helper = (k1.children_user + k1.children_system) - (k0.children_user + k0.children_system)
print(json.dumps({"own": round(own, 3), "helper": round(helper, 3),
                  "longer": round(max(own, helper), 3), "sum": round(own + helper, 3),
                  "wall": round(time.perf_counter() - t0, 3)}))
