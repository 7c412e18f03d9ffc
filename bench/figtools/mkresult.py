"""The nominal run through the SITL pair, pickled as the figures get it.

``python bench/figtools/mkresult.py [OUT.pkl]`` (default /tmp/nominal_result.pkl); the
other scripts here draw from it.
"""

import pickle
import sys

from fomav.scenario import plots
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl

out = sys.argv[1] if len(sys.argv) > 1 else "/tmp/nominal_result.pkl"
r = run_sitl(load_scenario("scenarios/paper-nominal.yaml"), controller="foritsm",
             progress=False, log=None)
with open(out, "wb") as f:
    pickle.dump(plots.figure_data(r), f)
print(len(r), "rows ->", out)
