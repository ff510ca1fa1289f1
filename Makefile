# MASC: `make demo` sets everything up and runs the demo; `make test` sets up and runs the gate.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
UV := $(VENV)/bin/uv
STAMP := $(VENV)/.installed
# The live workload estimator's model, trained from simulated participants at set-up.
MODEL := var/workload/model.joblib

# Type-checked: the schema tree and the pure cores.
TYPED := schemas masc/runtime/core.py masc/runtime/inprocess.py masc/runtime/processes.py \
         masc/lab/processes.py world services/arbiter services/autonomy/planner.py \
         services/autonomy/speed_limit.py services/wheel_gateway/envelope.py

.PHONY: setup demo test lint format typecheck pytest browser-deps clean bench

setup: $(STAMP) $(MODEL)

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check uv==0.13.15
	$(UV) pip install --python $(PY) -q -r requirements.lock
	$(UV) pip install --python $(PY) -q --no-deps -e .
	touch $@

$(MODEL): $(STAMP) config/workload.yaml config/workload_sim.yaml config/eyes.yaml config/screen_layout.yaml
	$(VENV)/bin/masc workload train --simulated --participants 6 --seed 1

# Debian's Chromium for the browser tests (Playwright drives it; no browser download).
browser-deps:
	@if [ ! -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) ; \
	  else echo "chromium missing: run 'sudo apt-get install chromium' (browser tests will be skipped)"; fi; \
	fi

demo: setup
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

pytest: setup browser-deps
	$(PY) -m pytest -q

test: lint typecheck pytest

bench: setup
	$(VENV)/bin/masc bench all

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache runs
