# Two commands on a fresh machine: `make demo` (the paper scenario, recorded and
# summarised) and `make test` (lint, then all tests). Both bootstrap .venv/ on their own.
# Day to day: `make test-fast` (lint, unit and node tests; no whole-graph runs).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PACKAGES := aff_common aff_sim aff_sensors aff_guidance aff_autopilot aff_recording aff_bringup
# Out-of-tree packages installed after the seven: the example plug-ins (docs/plugins.md).
EXAMPLES := examples/aff_pd_range examples/aff_radar_los
STAMP := $(VENV)/.installed
PYVER := import sys; print("%d.%d" % sys.version_info[:2])

# requirements.lock holds the pins of every Python README names (python_version markers), so
# pip picks those of the venv's own Python. The venv keeps the Python it was made with; a PYTHON
# given to make (`make venv PYTHON=python3.12`, or a path) remakes it when the versions differ,
# and a pythonX.Y that is not on PATH is looked for under pyenv too (tools/pythons.sh).
VENV_PYTHON := $(PYTHON)
ifneq ($(origin PYTHON),file)
VENV_PYTHON := $(or $(shell bash -c '. tools/pythons.sh && resolve_python "$$1"' _ '$(PYTHON)'),$(PYTHON))
VENV_WANT := $(shell { '$(VENV_PYTHON)' -c '$(PYVER)'; } 2>/dev/null)
ifneq ($(or $(VENV_WANT),none),$(shell $(PY) -c '$(PYVER)' 2>/dev/null))
REMAKE_VENV := 1
.PHONY: $(STAMP)
endif
endif

.PHONY: demo lint test test-fast bench venv check-pythons clean

venv: $(STAMP)

# Foxglove's own client code (npm), which tests/test_live.py runs against the live server:
# installed from its lockfile, again only when the lockfile changes (idempotent).
NODE_CLIENT := tools/foxglove_client
NODE_STAMP := $(NODE_CLIENT)/node_modules/.installed
$(NODE_STAMP): $(NODE_CLIENT)/package-lock.json
	@command -v npm >/dev/null || { echo "[setup] npm not found: make test needs Node.js 18+ and npm for tests/test_live.py (Foxglove's client code); install them (apt-get install nodejs npm)"; exit 1; }
	@echo "[setup] npm ci in $(NODE_CLIENT) (Foxglove's client packages)"
	@npm ci --prefix $(NODE_CLIENT) --no-audit --no-fund --loglevel=error
	@touch $(NODE_STAMP)

# Rebuilt only when the pins or a package's metadata change (idempotent).
$(STAMP): requirements.lock $(foreach p,$(PACKAGES),ros2_ws/src/$(p)/setup.py ros2_ws/src/$(p)/package.xml) \
		$(foreach e,$(EXAMPLES),$(e)/setup.py)
	@echo "[setup] creating $(VENV) with pinned dependencies (first run: about a minute)"
ifdef REMAKE_VENV
	@'$(VENV_PYTHON)' -c 'import sys' || { echo "[setup] PYTHON=$(PYTHON) does not run"; exit 1; }
	@test ! -d $(VENV) || echo "[setup] $(VENV) is of another Python: remaking it with $(VENV_PYTHON)"
	@rm -rf $(VENV)
endif
	@test -x $(PY) || '$(VENV_PYTHON)' -m venv $(VENV)
	@$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.lock
	@$(PY) -m pip install --quiet --disable-pip-version-check --no-deps \
		$(foreach p,$(PACKAGES),-e ros2_ws/src/$(p))
	@$(PY) -m pip install --quiet --disable-pip-version-check --no-deps \
		$(foreach e,$(EXAMPLES),-e $(e))
	@$(PY) -c 'from aff_sim.helicopter import kernel; from aff_autopilot import jk_kernel;\
		from aff_sim import point_mass; from aff_common import nn; kernel.warm_up();\
		jk_kernel.warm_up(); point_mass.warm_up(); nn.warm_up()'  # compile once into numba's cache
	@touch $(STAMP)
	@echo "[setup] ready: $(VENV)/bin/aff-sitl (Python $$($(PY) -c '$(PYVER)'))"

demo: $(STAMP)
	@$(VENV)/bin/aff-sitl demo

# ruff.toml holds the rules; a finding fails the target before any test runs.
lint: $(STAMP)
	@echo "[lint] ruff check"
	@$(VENV)/bin/ruff check .

test: lint $(NODE_STAMP)
	@$(PY) -m pytest

# The tests marked `graph` (whole graphs started through aff-sitl) are left out.
test-fast: lint
	@$(PY) -m pytest -m 'not graph'

bench: $(STAMP)
	@$(PY) bench/bench_startup.py
	@$(PY) bench/bench_rtf.py
	@$(PY) bench/bench_helicopter.py
	@$(PY) bench/bench_live.py

# Set-up and a 20 s run on each Python README names that this machine has (minutes each).
check-pythons:
	@tools/check_pythons.sh

clean:
	rm -rf $(VENV) runs build install log $(NODE_CLIENT)/node_modules
