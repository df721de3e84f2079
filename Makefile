# Two commands for a fresh machine with Python 3.10-3.13 (see README.md):
#   make run    set up .venv (ROS 2 Jazzy wheels and the rest, pinned in requirements.txt)
#               and run the main job with its embedded defaults
#   make test   set up .venv the same way, lint, and run the tests
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# DDS discovery stays on this machine unless the caller chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: run test lint bench setup clean-cache

setup: $(VENV)/.installed

# The warmup fills numba's cache (up to ~30 s, once), so that the first start is quick.
$(VENV)/.installed: requirements.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	$(PY) -m spindle_sim.ros.ament_index $(VENV)
	$(PY) -m spindle_sim.warmup
	touch $@

# make run records every published topic to out/recordings/ (about 3.7 MB per simulated second);
# make run RECORD= runs without recording.
RECORD ?= out/recordings/
run: setup
	$(VENV)/bin/spindle_node --status --ros-args -p record_path:=$(or $(RECORD),"''")

lint: setup
	$(VENV)/bin/ruff check spindle_sim test bench launch setup.py

# test-only: ROSS, the independent reference of test/test_flexible_ross.py (not needed to run)
$(VENV)/.installed-test: requirements-test.txt $(VENV)/.installed
	$(PY) -m pip install -q -r requirements-test.txt
	touch $@

test: lint $(VENV)/.installed-test
	$(PY) -m pytest -q test

bench: setup
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

clean-cache:
	find spindle_sim -name '*.nbi' -delete -o -name '*.nbc' -delete
