"""CPU seconds of the figure work in one fresh process: warm-up, then the 7 run figures.

Usage: python notes-figs/figcpu.py RESULT.pkl OUTDIR [--profile SORT] [--warm-only] [--only NAME[,NAME]]
(run with PYTHONPATH=<tree> to measure that tree). Prints one JSON line.
"""
import json, pickle, sys, time
c0 = time.process_time()
from fomav.scenario import plots
from fomav.scenario import figworker as fw
# as the worker warms up: with the GC off and the heap frozen after, where the tree does
_warm = fw._warm_quietly if hasattr(fw, "_lowest_priority") else fw._warm
r = pickle.load(open(sys.argv[1], "rb"))
out = sys.argv[2]
c1 = time.process_time()
_warm()
c2 = time.process_time()
if "--warm-only" in sys.argv:
    sys.exit(0)
per = {}
prof = None
if "--profile" in sys.argv:
    import cProfile
    prof = cProfile.Profile(); prof.enable()
names = sys.argv[sys.argv.index("--only") + 1].split(",") if "--only" in sys.argv else plots.FIGURES
for name in names:
    c = time.process_time()
    plots.plot_run(r, out, [name])
    per[name] = round(time.process_time() - c, 4)
c3 = time.process_time()
if prof:
    prof.disable()
    import pstats, io
    s = io.StringIO(); pstats.Stats(prof, stream=s).sort_stats(sys.argv[sys.argv.index("--profile") + 1]).print_stats(60)
    print(s.getvalue()[:14000], file=sys.stderr)
print(json.dumps({"pre": round(c1 - c0, 4), "warm": round(c2 - c1, 4), "draw": round(c3 - c2, 4),
                  "total": round(c3 - c1, 4), **per}))
