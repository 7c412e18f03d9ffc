# fomav: two commands to start: `make sitl` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
PYTEST  := $(BIN)/python -m pytest -q
JOBS    ?= 2
FAST    := not sitl and not gcs and not realtime

.PHONY: sitl test test-fast lint bench results clean

# uv installs the same releases as pip 3-4x faster (parallel downloads, no bytecode
# compilation up front); pip is the fallback when uv cannot be had.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	($(BIN)/python -m pip install -q uv && $(BIN)/uv pip install -q --python $(BIN)/python \
		-e '.[test]') || $(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

sitl: $(STAMP)
	$(BIN)/fomav sitl $(ARGS)

# Everything: all but the realtime tests on $(JOBS) workers (a core each, tests/conftest.py),
# then the realtime tests alone, since their assertions time the wall clock. Exit 5 (no test
# selected) of one part is fine when the other ran tests.
test: $(STAMP)
	$(BIN)/ruff check .
	$(PYTEST) -n $(JOBS) --dist loadfile -m "not realtime" $(PYTEST_ARGS); a=$$?; \
	$(PYTEST) -m realtime $(PYTEST_ARGS); b=$$?; \
	if [ $$a = 5 ] && [ $$b != 5 ]; then a=0; fi; \
	if [ $$b = 5 ] && [ $$a != 5 ]; then b=0; fi; \
	exit $$(( a > b ? a : b ))

# No real processes: under a minute.
test-fast: $(STAMP)
	$(PYTEST) -n $(JOBS) -m "$(FAST)" $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python -m bench

results: $(STAMP)
	$(BIN)/fomav results --out docs/results.md

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
