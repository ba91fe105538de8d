# `make demo` and `make test` each set up .venv from scratch on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow lint bench reproduce clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# CPU wheel of torch first (present on the project's machines); an unpinned torch would pull CUDA.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m agents.sweeps.demo --out demo_output
	$(PY) -m agents.cli sweep quick --out demo_output/quick
	$(PY) -m agents.cli plot demo_output/quick

# Two pytest-xdist workers (TEST_WORKERS=0 runs in one process; more help on bigger machines). Each
# test file stays on one worker (--dist loadfile), so its module fixtures (packings) are built once.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m pytest -q -m "not slow" -n $(TEST_WORKERS) --dist loadfile

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) benchmarks/throughput.py

reproduce: $(STAMP)   # docs/reproduction.md's sweeps, figures and summary (~1.5 h on 2 cores; resumable)
	$(PY) -m agents.cli reproduce

clean:
	rm -rf $(VENV) demo_output .pytest_cache
