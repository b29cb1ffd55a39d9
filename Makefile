# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
# Each creates the virtual environment it needs in .venv on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# pytest-xdist workers: the suite is compile-bound, one JAX process per core.
TEST_WORKERS ?= 2

.PHONY: demo test test-slow test-timed test-all lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,bench,gshhs,distributed]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/shiproute demo --out out/demo_result.json --plot out/demo_map.png

test: $(STAMP)
	$(PY) -m pytest -m "not slow" -n $(TEST_WORKERS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

test-slow: $(STAMP)
	$(PY) -m pytest -m "slow and not timed" -n $(TEST_WORKERS) --dist loadgroup

# Tests that check a wall time (a cold quick start within a minute, the first line within 2 s):
# one at a time, with nothing else running, so that the time measured is the command's own.
test-timed: $(STAMP)
	$(PY) -m pytest -m timed -p no:xdist

test-all: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS)

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) out .pytest_cache
