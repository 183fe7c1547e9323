# copacc — two commands are all the set-up there is:
#   make run    creates .venv from requirements.lock, installs copacc, runs the main job on the twin
#   make test   creates/updates the same .venv and runs the fast tests (-m "not slow")
# Everything is installed from requirements.lock: every package pinned and hash-checked, torch as
# its CPU build. `make lock` re-resolves the lock after a change of pyproject.toml's dependencies.

PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
LOCK   := requirements.lock
DEPS   := $(VENV)/.copacc-deps
STAMP  := $(VENV)/.copacc-installed
# Where the CPU build of torch comes from. pip first looks where its own configuration points
# (find-links, a local wheel folder: no download), then at PyTorch's CPU index.
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu
# `make lock TORCH_FIND_LINKS=<folder>` resolves torch from a folder of wheels instead of the index.
TORCH_FIND_LINKS ?=
# pytest-xdist worker processes for the test targets (`make test TEST_WORKERS=0` runs in one process)
TEST_WORKERS ?= 2
# $(call install_torch,<venv>): the lock's torch, hash-checked, from pip's own sources or TORCH_INDEX
install_torch = $(1)/bin/pip install --quiet --no-deps --require-hashes --no-index -r $(VENV)/torch.lock 2>/dev/null \
  || $(1)/bin/pip install --quiet --no-deps --require-hashes --index-url $(TORCH_INDEX) -r $(VENV)/torch.lock

.PHONY: run test lint test-slow test-all results crossover personalise calibration fleet docs bench bench-serve bench-fleet bench-tests mutants lock check-lowest venv deps unlocked clean

venv: $(STAMP)

# the locked dependencies alone (tests/test_packaging.py installs the wheel on top of them)
deps: $(DEPS)

$(DEPS): pyproject.toml $(LOCK)
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (copacc needs Python 3.11; set PYTHON=...)"; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@awk '/^torch==/{p=1} p{print; if ($$0 !~ /\\$$/) exit}' $(LOCK) > $(VENV)/torch.lock
	@$(call install_torch,$(VENV))
	$(PIP) install --quiet --require-hashes -r $(LOCK)
	@touch $(DEPS)

$(STAMP): $(DEPS) pyproject.toml
	@# setuptools warns, for every editable install with a package-dir mapping (conf/ -> copacc.conf),
	@# that a folder named like the package could shadow it: nothing to act on, so it is silenced.
	PYTHONWARNINGS=ignore $(PIP) install --quiet --no-deps --no-build-isolation -e .
	@touch $(STAMP)

run: $(STAMP)
	$(PY) -m copacc.cli.train experiment=paper

test: $(STAMP) lint
	$(PY) -m pytest -m "not slow" -q -n $(TEST_WORKERS) --dist worksteal

# ruff with the rules of pyproject.toml's [tool.ruff] (part of `make test`, so CI runs it)
lint: $(STAMP)
	$(VENV)/bin/ruff check copacc tests benchmarks

test-slow: $(STAMP)
	$(PY) -m pytest -m slow -q -n $(TEST_WORKERS) --dist loadgroup

test-all: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

# The default leaderboard (paper pipeline, ablations, end-to-end baselines; protocol cv) on the
# default twin, then docs/results.md and the README's headline table from the MLflow store.
results: $(STAMP)
	$(PY) -m copacc.cli.results

# The crossover: the hybrids against GPR, ridge and the MLP over the twin's latent-intent level (5 levels
# x 3 seeds, protocol cv); then docs/crossover.md and the README's crossover block from the MLflow store.
crossover: $(STAMP)
	$(PY) -m copacc.cli.crossover

# Does it personalise? The counterfactual validation and the closed loop on twin seeds 0-2, then
# docs/personalisation.md and the README's personalisation block (copacc.report.personalise).
personalise: $(STAMP)
	$(PY) -m copacc.cli.personalise

# The predictive distributions (CRPS, coverage, interval width; protocol cv) of the paper pipeline and the
# end-to-end baselines on the default twin; then docs/calibration.md and the README's calibration block.
calibration: $(STAMP)
	$(PY) -m copacc.cli.calibration

# The fleet job on the twin's 100-driver fleet (personal / population / prior per driver, the learning
# curve, the break-even), then docs/fleet.md and the README's fleet block from its MLflow run.
FLEET_ARGS ?=
fleet: $(STAMP)
	$(PY) -m copacc.cli.fleet experiment=fleet $(FLEET_ARGS)
	$(PY) -m copacc.cli.fleet_page

# Rewrite the generated blocks of README.md and docs/*.md from the default twin (copacc.report.docs).
docs: $(STAMP)
	$(PY) -m copacc.cli.docs

bench: $(STAMP)
	$(PY) benchmarks/bench_twin.py
	$(PY) benchmarks/bench_zoo.py

# Single-context latency and batch throughput: each model's predict against its ONNX export (README block).
bench-serve: $(STAMP)
	$(PY) benchmarks/bench_serve.py

# Cost against fleet size (simulation, EventSet build, the pooled fit; serial vs the engine) and the
# scalable Ward's agreement with Ward: benchmarks/results/ and the README's bench-fleet block.
bench-fleet: $(STAMP)
	$(PY) benchmarks/bench_fleet.py --readme

# make test cold at a base commit (ece253f: before the test-suite issue) and at HEAD, side by side:
# docs/testing.md's bench-tests block (commit first: HEAD is checked out into a worktree).
bench-tests: $(STAMP)
	$(PY) benchmarks/bench_tests.py --readme

# Mutation testing of the modules that decide the verdict (tests/mutants.py; outside CI, ~1 h on 2 cores):
# docs/mutants/*.json and the kill rates of docs/mutants/summary.md.
mutants: $(STAMP)
	$(PY) -m tests.mutants

# Re-resolve requirements.lock (newest releases within pyproject.toml's bounds, for CPython 3.11 on
# Linux x86_64, with hashes), then `make test`. uv comes from the lock itself.
lock: $(STAMP)
	$(VENV)/bin/uv pip compile pyproject.toml --extra dev --group reference --generate-hashes \
	  --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
	  $(if $(TORCH_FIND_LINKS),--no-sources --find-links $(TORCH_FIND_LINKS),) \
	  --custom-compile-command "make lock" --upgrade -o $(LOCK)

# The oldest releases pyproject.toml's lower bounds admit (uv's lowest-direct resolution; torch as
# in the lock), in a scratch venv, and the fast tests against them: are the lower bounds true?
LOWEST_VENV ?= /tmp/copacc-lowest-venv
check-lowest: $(STAMP)
	$(VENV)/bin/uv pip compile pyproject.toml --extra dev --resolution lowest-direct \
	  --python-version 3.11 --python-platform x86_64-manylinux_2_28 --quiet \
	  $(if $(TORCH_FIND_LINKS),--no-sources --find-links $(TORCH_FIND_LINKS),) \
	  --override $(VENV)/torch.lock -o $(VENV)/lowest.txt
	rm -rf $(LOWEST_VENV) && $(PYTHON) -m venv $(LOWEST_VENV)
	@$(call install_torch,$(LOWEST_VENV))
	$(LOWEST_VENV)/bin/pip install --quiet -r $(VENV)/lowest.txt "setuptools>=77"
	PYTHONWARNINGS=ignore $(LOWEST_VENV)/bin/pip install --quiet --no-deps --no-build-isolation -e .
	$(LOWEST_VENV)/bin/python -m pytest -m "not slow" -q -p no:cacheprovider -n 2

# Other platforms or Pythons (the lock is resolved for CPython 3.11 on Linux x86_64), or another
# torch build (e.g. `make unlocked TORCH_INDEX=https://download.pytorch.org/whl/cu128`): the newest
# releases within pyproject.toml's bounds, into the same .venv. Not what the tests were run with.
unlocked:
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --index-url $(TORCH_INDEX) torch
	$(PIP) install --quiet -e ".[dev]"
	@touch $(DEPS) $(STAMP)

clean:
	rm -rf $(VENV) .venv-ci outputs multirun data/cache .pytest_cache build dist
