"""Timeline of one `fomav scenario run` (in this process): phases by wrapped functions."""
import sys, time, os
T0 = time.perf_counter()
def mark(what):
    print(f"{time.perf_counter()-T0:7.3f} {what}  (cpu {time.process_time():.3f}, load {os.getloadavg()[0]:.1f})", file=sys.stderr)
import importlib
def wrap(modname, attr, label=None):
    m = importlib.import_module(modname)
    f = getattr(m, attr)
    def w(*a, **k):
        mark(f"> {label or attr}")
        try:
            return f(*a, **k)
        finally:
            mark(f"< {label or attr}")
    setattr(m, attr, w)
mark("start")
import fomav.commands.scenario as cs
wrap("fomav.commands.scenario", "fly")
wrap("fomav.commands.scenario", "finish_logs")
import fomav.scenario.runs as runs
wrap("fomav.scenario.runs", "write_run")
wrap("fomav.scenario.runs", "report_markdown")
wrap("fomav.scenario.report", "summarize")
cs.summarize = sys.modules["fomav.scenario.report"].summarize
import fomav.scenario.sitl_runner as sr
wrap("fomav.scenario.sitl_runner", "merge_records")
wrap("fomav.scenario.sitl_runner", "_wait_with_progress")
P = sr.Pair
orig_start = P.start
def st(self):
    mark("> pair.start"); orig_start(self); mark("< pair.start")
P.start = st
import fomav.scenario.figworker as fw
o = fw.FigureWorker.plot_run
def pr(self, *a, **k):
    mark("> plot_run"); r = o(self, *a, **k); mark("< plot_run"); return r
fw.FigureWorker.plot_run = pr
from fomav.cli import main
mark("imported")
sys.argv = ["fomav", "scenario", "run", "scenarios/paper-nominal.yaml", "--controller", "foritsm", "--no-progress", *os.environ.get("TL_EXTRA","").split(), "--out", "/tmp/tl"]
try:
    main()
except SystemExit:
    pass
mark("end")
