# Developer commands. `make demo` and `make test` are the two set-up commands of README.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
STAMP_DEV := $(VENV)/.installed-dev
# One torch / BLAS thread: tests stay stable and share the cores (on a free machine, 2 threads
# are faster for one training run: benchmarks.md).
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export MUJOCO_GL ?= egl
# Test processes: pytest-xdist workers, one test file each at a time (a file's module fixtures
# are built once); two fill a 2-core machine, one torch thread each. TEST_WORKERS=0 runs serially.
TEST_WORKERS ?= 2
PYTEST_WORKERS := -n $(TEST_WORKERS) --dist loadfile

.PHONY: install install-dev demo test test-all lint format type docs bench clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

# torch first, pinned to the CPU wheel that these machines carry, so that nothing pulls a CUDA build.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e .
	touch $@

$(STAMP_DEV): pyproject.toml $(STAMP)
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

install: $(STAMP)
install-dev: $(STAMP_DEV)

demo: $(STAMP)
	$(PY) -m sb3_continuing.demo

test: $(STAMP_DEV)
	$(PY) -m pytest $(PYTEST_WORKERS)

test-all: $(STAMP_DEV)
	$(PY) -m pytest $(PYTEST_WORKERS) -m "slow or not slow"

lint: $(STAMP_DEV)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP_DEV)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

type: $(STAMP_DEV)
	$(VENV)/bin/mypy sb3_continuing wrappers benchmarks

docs: $(STAMP_DEV)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

bench: $(STAMP_DEV)
	$(PY) benchmarks/speed.py
	$(PY) benchmarks/memory.py

clean:
	rm -rf build dist *.egg-info site .pytest_cache .mypy_cache .ruff_cache
