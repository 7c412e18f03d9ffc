# fomav: two commands to start: `make sitl` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
PYTEST  := $(BIN)/python -m pytest -q
JOBS    ?= 2
FAST    := not sitl and not gcs and not realtime
# The files of the realtime tests (tests/conftest.py fails a run where one sits elsewhere):
# the real-time parts collect these, not the whole suite (~2 s against ~6 s each).
RT_FILES := $(if $(PYTEST_ARGS),,$(shell grep -l "mark.realtime" tests/test_*.py))

.PHONY: sitl test test-fast lint bench results verdicts core clean

# What the suite's processes import, compiled once after the install: uv compiles no
# bytecode (pip's compiling every installed module is most of its install time), and where
# PYTHONDONTWRITEBYTECODE is set each process would compile pymavlink's dialect anew.
WARM    := fomav.cli fomav.commands.fc fomav.commands.sim fomav.commands.sitl \
	fomav.commands.scenario fomav.commands.replay fomav.commands.log fomav.commands.sweep \
	fomav.commands.tune fomav.commands.results fomav.fc.process fomav.scenario.sitl_runner \
	fomav.scenario.inprocess fomav.scenario.report fomav.scenario.plots fomav.scenario.sweep \
	fomav.log.tools fomav.log.plot fomav.replay.player sim.server sim.cli pymavlink.mavutil \
	pymavlink.dialects.v20.ardupilotmega pymavlink.dialects.v10.ardupilotmega \
	matplotlib.pyplot scipy.integrate scipy.optimize scipy.special tqdm

# uv installs the same releases as pip 3-4x faster; pip is the fallback when uv cannot be had.
# The install compiles nothing (FOMAV_NO_COMPILE): `make core` builds the core in place, once;
# the install's build runs in a directory of its own that `make core` never sees, so the
# core would be compiled twice.
$(STAMP): pyproject.toml setup.py
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	($(BIN)/python -m pip install -q uv && FOMAV_NO_COMPILE=1 $(BIN)/uv pip install -q \
		--python $(BIN)/python -e '.[test]') || \
		FOMAV_NO_COMPILE=1 $(BIN)/python -m pip install -q -e '.[test]'
	env -u PYTHONDONTWRITEBYTECODE MPLBACKEND=Agg $(BIN)/python -c \
		"import importlib, sys; [importlib.import_module(m) for m in sys.argv[1:]]" $(WARM)
	touch $(STAMP)

# The compiled per-step core (setup.py, docs/performance.md): rebuilds the modules whose
# source changed since the last build (a no-op takes under a second). Then the bytecode of
# every module of ours: WARM reaches only what is imported at import time, and where no
# bytecode is written a run would compile each lazily imported or edited module anew.
core: $(STAMP)
	PYTHONWARNINGS=ignore $(BIN)/python setup.py -q build_ext --inplace
	$(BIN)/python -m compileall -q fomav sim mavshared

sitl: core
	$(BIN)/fomav sitl $(ARGS)

# Everything: all but the realtime tests on $(JOBS) workers (a core each, tests/conftest.py),
# then the realtime tests alone, since their assertions time the wall clock, then the
# two_at_once ones (ground stations flying the pair in real time, ~40 % of a core each;
# their assertions are behaviour) two at a time. A realtime test that fails runs once more
# (a stall of the shared host can starve even SCHED_FIFO loops for seconds); the summary
# lists each rerun (R), and a second failure fails. Exit 5 (no test selected) of a part is
# fine when another ran tests.
test: core
	$(BIN)/ruff check .
	$(PYTEST) -n $(JOBS) --dist loadfile -m "not realtime" $(PYTEST_ARGS); a=$$?; \
	$(PYTEST) -m "realtime and not two_at_once" --reruns 1 -rR $(PYTEST_ARGS) $(RT_FILES); b=$$?; \
	$(PYTEST) -n $(JOBS) --dist load -m two_at_once --reruns 1 -rR $(PYTEST_ARGS) $(RT_FILES); c=$$?; \
	worst=0; ran=0; for x in $$a $$b $$c; do \
		if [ $$x != 5 ]; then ran=1; if [ $$x -gt $$worst ]; then worst=$$x; fi; fi; done; \
	if [ $$ran = 0 ]; then worst=5; fi; exit $$worst

# No real processes: under a minute.
test-fast: core
	$(PYTEST) -n $(JOBS) -m "$(FAST)" $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .

bench: core
	$(BIN)/python -m bench

results: core
	$(BIN)/fomav results --out docs/results.md

# The SITL section of docs/results.md: 20 seeds x the paper's scenarios x 3 controllers,
# every restart of `fomav tune --restarts` (tuning/) too (docs/runner.md).
verdicts: core
	$(BIN)/fomav results --transport sitl --seeds 20 --restarts tuning --out docs/results.md

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
	find fomav sim mavshared -name '*.so' -delete -o -name '*.c' -delete
