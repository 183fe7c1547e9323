# copacc — two commands are all the set-up there is:
#   make run    creates .venv, installs copacc, runs the main job on the embedded default (the twin)
#   make test   creates/updates the same .venv and runs the fast tests (-m "not slow")
# torch is pinned to the CPU build through constraints.txt (an open range pulls CUDA wheels).

PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
STAMP  := $(VENV)/.copacc-installed

.PHONY: run test test-all bench bench-fleet venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (copacc needs Python >= 3.11; set PYTHON=...)"; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PIP) install --quiet -c constraints.txt -e ".[dev]"
	@touch $(STAMP)

run: $(STAMP)
	$(PY) -m copacc.cli.train experiment=paper

test: $(STAMP)
	$(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_twin.py
	$(PY) benchmarks/bench_zoo.py

bench-fleet: $(STAMP)
	$(PY) benchmarks/bench_twin.py --fleet

clean:
	rm -rf $(VENV) outputs multirun data/cache .pytest_cache
