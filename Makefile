# Two commands on a fresh machine: `make demo` (the paper scenario, recorded and
# summarised) and `make test` (lint, then all tests). Both bootstrap .venv/ on their own.
# Day to day: `make test-fast` (lint, unit and node tests; no whole-graph runs).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PACKAGES := aff_common aff_sim aff_sensors aff_guidance aff_autopilot aff_recording aff_bringup
STAMP := $(VENV)/.installed

.PHONY: demo lint test test-fast bench venv clean

venv: $(STAMP)

# Rebuilt only when the pins or a package's metadata change (idempotent).
$(STAMP): requirements.lock $(foreach p,$(PACKAGES),ros2_ws/src/$(p)/setup.py ros2_ws/src/$(p)/package.xml)
	@echo "[setup] creating $(VENV) with pinned dependencies (first run: about a minute)"
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.lock
	@$(PY) -m pip install --quiet --disable-pip-version-check --no-deps \
		$(foreach p,$(PACKAGES),-e ros2_ws/src/$(p))
	@touch $(STAMP)
	@echo "[setup] ready: $(VENV)/bin/aff-sitl"

demo: $(STAMP)
	@$(VENV)/bin/aff-sitl demo

# ruff.toml holds the rules; a finding fails the target before any test runs.
lint: $(STAMP)
	@echo "[lint] ruff check"
	@$(VENV)/bin/ruff check .

test: lint
	@$(PY) -m pytest

# The tests marked `graph` (whole graphs started through aff-sitl) are left out.
test-fast: lint
	@$(PY) -m pytest -m 'not graph'

bench: $(STAMP)
	@$(PY) bench/bench_rtf.py
	@$(PY) bench/bench_helicopter.py

clean:
	rm -rf $(VENV) runs build install log
