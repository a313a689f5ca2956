# Everything runs from .venv, created and filled from pyproject.toml on first use.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
NATIVE := build/native/.built-stamp
MISSION ?= models/missions/paper-circle.yaml
OUT ?= runs/paper-circle

WEB_VENDOR := web/public/vendor/VERSIONS.json
NODE_TEST := tests/foxglove
NODE_STAMP := $(NODE_TEST)/node_modules/.package-lock.json

.PHONY: install web system-deps node-deps up test test-fast lint bench models clean

install: $(STAMP) $(NATIVE)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,native]'
	@touch $(STAMP)

# The compiled core (native/: the mission loop in C++ against the pin wheel's own headers and
# libraries, into services/native/). Needs a C++ compiler (Debian: g++); CMake and Ninja come
# from pip. A few minutes the first time; then only what changed.
$(NATIVE): $(STAMP) native/CMakeLists.txt native/extension.cmake native/build.py $(wildcard native/*.cpp native/*.hpp)
	@command -v c++ >/dev/null || scripts/system-deps /usr/bin/g++=g++
	$(PY) native/build.py
	@touch $(NATIVE)

# The dashboard's browser libraries, pinned by web/package-lock.json: npm installs them, then
# web/vendor.mjs copies the files the page loads into web/public/vendor (served by the API; no
# CDN, no build). Needs Node.js and npm (Debian: apt-get install nodejs npm).
web: $(WEB_VENDOR)

$(WEB_VENDOR): web/package.json web/package-lock.json web/vendor.mjs
	@command -v npm >/dev/null || scripts/system-deps /usr/bin/npm=npm
	cd web && npm ci --no-audit --no-fund --loglevel=error
	cd web && node vendor.mjs

# What pip cannot install, as PATH=PACKAGE, installed with apt-get when missing (as root; else
# the command to run is printed). The browser tests drive Debian's chromium through Playwright,
# which downloads no browser here; node and npm run the Foxglove loader test (tests/foxglove).
# The API's tests start a PostgreSQL server of their own (tests/support/postgres.py; the metapackage's
# copyright file says it is installed, whatever its version). `up` needs none: the viewer opens
# in the user's own browser.
SYSTEM_DEPS := /usr/bin/chromium=chromium /usr/share/doc/postgresql/copyright=postgresql \
	/usr/bin/node=nodejs /usr/bin/npm=npm

system-deps:
	@scripts/system-deps $(SYSTEM_DEPS)

# The Foxglove loader test's node packages (Foxglove's own, from npm), pinned by the lockfile.
node-deps: $(NODE_STAMP)

$(NODE_STAMP): $(NODE_TEST)/package.json $(NODE_TEST)/package-lock.json
	cd $(NODE_TEST) && npm ci --no-audit --no-fund --loglevel=error
	@touch $(NODE_STAMP)

up: $(STAMP) $(NATIVE) $(WEB_VENDOR)
	$(VENV)/bin/flyalong up --submit $(MISSION)

test: system-deps $(STAMP) $(NATIVE) $(WEB_VENDOR) $(NODE_STAMP)
	$(PY) -m ruff check services tests bench models flyalong examples
	@# The in-process tiers over both cores (their tests share nothing); what starts processes,
	@# a bus or a browser runs one test at a time: its timeouts are for a machine not loaded twice.
	$(PY) -m pytest -q -n 2 -m "not system and not browser and not soak" --durations=15
	$(PY) -m pytest -q -m "system or browser or soak" --durations=30

# The in-process tier only: no process started, no bus, no browser, nothing long (< 1 min).
test-fast: $(STAMP) $(NATIVE)
	$(PY) -m ruff check services tests bench models flyalong examples
	$(PY) -m pytest -q -n 2 -m "not system and not browser and not soak and not slow"

bench: $(STAMP) $(NATIVE)
	$(PY) bench/run

models: $(STAMP)
	$(PY) models/build_models.py

clean:
	rm -rf $(VENV) build services/native/_native*.so runs .pytest_cache web/node_modules web/public/vendor $(NODE_TEST)/node_modules
