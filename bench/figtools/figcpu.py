"""CPU seconds of the figure work in one fresh process: the warm-up, then each figure.

``python bench/figtools/figcpu.py RESULT.pkl OUTDIR [--warm-only] [--only a,b]
[--profile SORT]`` with the tree measured on ``PYTHONPATH``; one JSON line.
"""

import json
import pickle
import sys
import time

c0 = time.process_time()
from fomav.scenario import figworker as fw  # noqa: E402
from fomav.scenario import plots  # noqa: E402

# as the worker warms up: the GC off and the heap frozen after, where the tree does so
warm = fw._warm_frozen if hasattr(fw, "_lowest_priority") else fw._warm
with open(sys.argv[1], "rb") as f:
    r = pickle.load(f)
out = sys.argv[2]
c1 = time.process_time()
warm()
c2 = time.process_time()
if "--warm-only" in sys.argv:
    print(json.dumps({"pre": round(c1 - c0, 4), "warm": round(c2 - c1, 4)}))
    sys.exit(0)
per = {}
prof = None
if "--profile" in sys.argv:
    import cProfile

    prof = cProfile.Profile()
    prof.enable()
names = sys.argv[sys.argv.index("--only") + 1].split(",") if "--only" in sys.argv else plots.FIGURES
for name in names:
    c = time.process_time()
    plots.plot_run(r, out, [name])
    per[name] = round(time.process_time() - c, 4)
c3 = time.process_time()
if prof:
    import io
    import pstats

    prof.disable()
    s = io.StringIO()
    order = sys.argv[sys.argv.index("--profile") + 1]
    pstats.Stats(prof, stream=s).sort_stats(order).print_stats(60)
    print(s.getvalue(), file=sys.stderr)
print(json.dumps({"pre": round(c1 - c0, 4), "warm": round(c2 - c1, 4), "draw": round(c3 - c2, 4),
                  "total": round(c3 - c1, 4), **per}))
