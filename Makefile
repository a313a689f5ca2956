# Everything runs from .venv, created and filled from pyproject.toml on first use.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
MISSION ?= models/missions/paper-circle.yaml
OUT ?= runs/paper-circle

.PHONY: install up test test-fast lint bench models clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

up: $(STAMP)
	$(VENV)/bin/flyalong up --submit $(MISSION)

test: $(STAMP)
	$(PY) -m ruff check services tests bench models
	$(PY) -m pytest -q

# The in-process tier only: no process started, no bus, no browser, nothing long (< 1 min).
test-fast: $(STAMP)
	$(PY) -m ruff check services tests bench models
	$(PY) -m pytest -q -m "not system and not browser and not soak and not slow"

bench: $(STAMP)
	$(PY) bench/kinematics.py

models: $(STAMP)
	$(PY) models/build_models.py

clean:
	rm -rf $(VENV) runs .pytest_cache
