# Everything runs from .venv, created and filled from pyproject.toml on first use.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
MISSION ?= models/missions/paper-circle.yaml
OUT ?= runs/paper-circle

.PHONY: install up test test-deps lint bench models clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

up: $(STAMP)
	$(VENV)/bin/flyalong up --submit $(MISSION)

test: $(STAMP) test-deps
	$(PY) -m ruff check services tests bench models
	$(PY) -m pytest -q

# System packages the tests need: PostgreSQL (the API's tests start a server of their own).
test-deps:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql; \
	  else \
	    echo "make test needs PostgreSQL: apt-get install -y postgresql (as root)" >&2; exit 1; \
	  fi; }

bench: $(STAMP)
	$(PY) bench/kinematics.py

models: $(STAMP)
	$(PY) models/build_models.py

clean:
	rm -rf $(VENV) runs .pytest_cache
