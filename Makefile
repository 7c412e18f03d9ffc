# fomav: two commands to start: `make sitl` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: sitl test lint bench results verdicts core clean

$(STAMP): pyproject.toml setup.py
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

# The compiled per-step core (setup.py, docs/performance.md): rebuilds the modules whose
# source changed since the last build (a no-op takes under a second).
core: $(STAMP)
	PYTHONWARNINGS=ignore $(BIN)/python setup.py -q build_ext --inplace

sitl: core
	$(BIN)/fomav sitl $(ARGS)

test: core
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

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
