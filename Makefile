# Two commands on a fresh machine: `make demo` and `make test`. Both set everything up first.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SYSTEM_PACKAGES := libusb-1.0-0 libgl1 libgomp1 iproute2
export MPLBACKEND := Agg

.PHONY: setup system-packages demo test test-quick test-all bench lock clean

setup: system-packages $(STAMP)

# open3d needs libusb at import time; install what is missing (as root, or through sudo).
system-packages:
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

# every package at the version in constraints.txt, so each fresh machine (and CI) gets the same
# type checker, linter, simulator and numerics; `make lock` refreshes the file
$(STAMP): pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev,ray]'   # ray: the tests run the Ray backend on a real local Ray
	$(PY) -m objcomp_replay.kernels   # compile the numba kernels into their cache now, not in the first episode
	@touch $(STAMP)

demo: setup
	$(PY) -m objcomp_replay demo --out demo-output

# lint, types, the layer contracts ([tool.importlinter] in pyproject.toml), then the whole test
# suite (slow tests included): what CI runs (.ci/run). The suite runs on every core
# (pytest-xdist), one test file per worker so a file's module fixtures are built once; the 25
# slowest tests are listed at the end of the run.
test: setup
	$(PY) -m ruff check .
	$(PY) -m mypy
	$(VENV)/bin/lint-imports --no-cache
	$(PY) -m pytest -q -n auto --dist loadfile --durations=25

# the quick local loop: the same lint, types and layer contracts, then the tests not marked
# `slow` (917 of the 1004), on every core, one file per worker. It leaves out the real-Ray and
# two-worker pool runs, the two-node Ray cluster, the real Ctrl-C of a running simulate, the
# restore of every evaluation scene, the notebook, the plugin installs, the profiler, all but one
# reproduce run, the compare reports on synthetic tables and most CLIs in a fresh interpreter;
# `make test` runs them all. 1 min 42 s on an idle two-core machine (mypy's cache warm; a cold
# cache adds 30 s once); on a busy one 2-3.5 min.
test-quick: setup
	$(PY) -m ruff check .
	$(PY) -m mypy
	$(VENV)/bin/lint-imports --no-cache
	$(PY) -m pytest -q -n auto --dist loadfile -m 'not slow' --durations=10

# kept for old habits: the same as `make test`
test-all: test

bench: setup
	$(PY) -m pip install -q -c constraints.txt -e '.[dev,bench]'
	@for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# re-resolve every dependency at its newest allowed version in a scratch venv and write the pins;
# then run `make clean test` to check the refreshed set before committing constraints.txt
lock:
	rm -rf .venv-lock
	python3 -m venv .venv-lock
	.venv-lock/bin/python -m pip install -q --upgrade pip
	.venv-lock/bin/python -m pip install -q -e '.[dev,ray,bench,screenshot]'
	{ echo "# Exact versions of every package \`make setup\` installs (the dev tools and the packages that decide"; \
	  echo "# results: pybullet, numba, numpy, ...). Refresh with \`make lock\` (docs/setup.md)."; \
	  .venv-lock/bin/python -m pip freeze --exclude-editable | grep -v -i '^objcomp' | sort -f; } > constraints.txt
	rm -rf .venv-lock

clean:
	rm -rf $(VENV) demo-output .pytest_cache
