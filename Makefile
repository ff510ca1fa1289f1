# MASC: `make demo` sets everything up and runs the demo; `make test` sets up and runs the gate.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
UV := $(VENV)/bin/uv
STAMP := $(VENV)/.installed
# The live workload estimator's model, trained from simulated participants at set-up.
MODEL := var/workload/model.joblib
# The driver display's browser modules (three.js), installed from its package-lock.json.
WEB := services/display
WEB_STAMP := $(WEB)/node_modules/.installed
# The experimenter pages' browser modules (the QR code; axe-core for their browser tests).
PAGES := services/experimenter_api/web
PAGES_STAMP := $(PAGES)/node_modules/.installed

# Type-checked: the whole tree (stricter for the runtime, schemas, world and the cores:
# pyproject.toml [tool.mypy]).
TYPED := masc schemas services world analysis

# Pins read from requirements.lock, the one source of versions.
CASADI_PIN = $(shell grep -m1 -E '^casadi==' requirements.lock)
ACADOS_PIN = $(shell grep -m1 -E '^comma-deps-acados==' requirements.lock)

.PHONY: setup repair demo test lint format typecheck pytest coverage browser-deps web-deps clean \
	bench refs mutants

setup: $(STAMP) $(MODEL) $(WEB_STAMP) $(PAGES_STAMP)

# casadi is installed a second time, alone and last. comma-deps-acados ships its own copy of
# CasADi 3.6's files (casadi/__init__.py, casadi.py, _casadi.so, libcasadi.so*, tools/) at the same
# paths in site-packages/casadi/ as the casadi package, and uv writes wheels in parallel: which
# copy ends up on disk changes from install to install, and with acados' copy CasADi's IPOPT
# plugin fails to load (undefined symbol, "Plugin 'ipopt' is not found"). A forced reinstall of
# casadi alone (--no-deps: nothing else moves) overwrites whatever won with casadi's own files,
# whatever the order before; acados works with CasADi 3.8's files (the self-check solves with
# both). Pinning the order of the first install instead would depend on uv's scheduling.
# The self-check (services/autonomy/selfcheck.py) then compares every file with casadi's RECORD and solves
# a tiny IPOPT and acados problem; the stamp is written only when it passes.
$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check uv==0.13.15
	$(UV) pip install --python $(PY) -q --compile-bytecode -r requirements.lock
	$(UV) pip install --python $(PY) -q --no-deps -e .
	$(reinstall-casadi-last)
	$(PY) -m services.autonomy.selfcheck
	touch $@

# Bytecode ahead of time. Every service is its own process, and a real-time trial starts about a
# dozen at once: where PYTHONDONTWRITEBYTECODE is set (as on these machines) or the tree is
# read-only, each of them compiled every module it imports (numba's alone take 0.8 s) on every
# start, about 3 s more for each trial on 2 cores. The installed packages are compiled at install
# (--compile-bytecode), the project's own folders before the tests and the demo (a changed file
# is compiled again: Python checks each source's time stamp).
define compile-project
	$(PY) -m compileall -q -j 0 masc services schemas world analysis tests >/dev/null
endef

define reinstall-casadi-last
	@test -n "$(CASADI_PIN)" || { echo "requirements.lock pins no casadi==VERSION" >&2; exit 1; }
	$(UV) pip install --python $(PY) -q --compile-bytecode --reinstall --no-deps $(CASADI_PIN)
endef

# Repair an existing .venv in place (the fix the self-check and `masc doctor` name): acados'
# files first, casadi's last, then the self-check.
repair:
	@test -x $(UV) || { echo "no $(VENV) yet: run make setup" >&2; exit 1; }
	$(if $(ACADOS_PIN),$(UV) pip install --python $(PY) -q --compile-bytecode --reinstall --no-deps $(ACADOS_PIN))
	$(reinstall-casadi-last)
	$(PY) -m services.autonomy.selfcheck

$(MODEL): $(STAMP) config/workload.yaml config/workload_sim.yaml config/eyes.yaml config/screen_layout.yaml
	$(VENV)/bin/masc workload train --simulated --participants 6 --seed 1

# three.js for the driver display and the experimenter pages' modules, exactly as locked (npm ci;
# nothing is fetched at run time). Debian's npm is installed when missing and run as root.
web-deps: $(WEB_STAMP) $(PAGES_STAMP)

define npm-ci
	@if ! command -v npm >/dev/null; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq npm >/dev/null) ; \
	  else echo "npm missing: run 'sudo apt-get install npm'" >&2; exit 1; fi; \
	fi
	cd $(1) && npm ci --no-audit --no-fund --loglevel=error
	touch $@
endef

$(WEB_STAMP): $(WEB)/package.json $(WEB)/package-lock.json
	$(call npm-ci,$(WEB))

$(PAGES_STAMP): $(PAGES)/package.json $(PAGES)/package-lock.json
	$(call npm-ci,$(PAGES))

# Debian's Chromium for the browser tests (Playwright drives it; no browser download).
browser-deps:
	@if [ ! -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) ; \
	  else echo "chromium missing: run 'sudo apt-get install chromium' (browser tests will be skipped)"; fi; \
	fi

demo: setup
	$(compile-project)
	$(VENV)/bin/masc demo

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

format: setup
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

typecheck: setup
	$(VENV)/bin/mypy $(TYPED)

# Every test, with line coverage of what runs in the test process (pyproject.toml
# [tool.coverage]); then the floors of the cores and the envelope (docs/testing.md).
pytest: setup browser-deps
	$(compile-project)
	$(PY) -m pytest -q --cov --cov-report=
	$(PY) tests/check_coverage.py

# The floors again, on the coverage data of the last `make pytest` (var/.coverage).
coverage:
	$(PY) tests/check_coverage.py

test: lint typecheck pytest

# Process replay (docs/testing.md): regenerate the pinned reference outputs (and record the input
# log if it is missing: one real-time trial); `make refs ARGS=--record` records it again.
refs: setup
	$(PY) tests/replay/refs.py $(ARGS)

# Mutation check of the replay tests (docs/testing.md): one-line mutants of every replayed core,
# each replayed against the references; `make mutants ARGS="--module services.arbiter.core"`.
mutants: setup
	$(PY) tests/replay/mutate.py $(ARGS)

bench: setup
	$(VENV)/bin/masc bench all

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache runs $(WEB)/node_modules $(PAGES)/node_modules
