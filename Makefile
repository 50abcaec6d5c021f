# Two commands do all the set-up on a fresh machine: `make serve` and `make test`.
# Each creates .venv when it is missing and installs the project into it.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: serve test test-fast coverage lint browser install install-test clean

$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "exogait needs Python >= 3.11 (set PYTHON=...)")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Stamps re-run the install whenever pyproject.toml or constraints.txt changes. The runtime
# dependencies are pinned by constraints.txt, as in the Docker image: the same science stamp.
$(VENV)/.installed: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet -c constraints.txt -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	@touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

# The REST API and the live view (http://127.0.0.1:8000/live/) on the embedded SQLite
# database. Set EXOGAIT_DATABASE_URL for PostgreSQL.
serve: install
	$(BIN)/exogait serve

lint: install-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	$(BIN)/hadolint Dockerfile

# The browser tests drive Debian's chromium (never a browser download): installed here when
# missing and running as root, as CI does.
browser:
	@test -x /usr/bin/chromium || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else \
	    echo "the browser tests need Debian's chromium: sudo apt-get install chromium"; exit 1; \
	  fi; }

# Every test, on TEST_WORKERS processes (pytest-xdist): a module to a process, so that its
# module fixtures are made once, the longest modules first (tests/conftest.py).
PYTEST := $(BIN)/python -m pytest
TEST_WORKERS ?= 2
XDIST := -n $(TEST_WORKERS) --dist loadgroup
test: lint browser
	$(PYTEST) $(XDIST)

# The edit-and-check loop: every test but the slow, browser and PostgreSQL ones (pytest markers,
# pyproject.toml). `make test` before committing.
FAST := not slow and not browser and not postgres
test-fast: install-test
	$(PYTEST) -m "$(FAST)" $(XDIST)

# Line coverage of models, sessions, web and server over every test (COVERAGE_TESTS for fewer:
# `make coverage COVERAGE_TESTS='-m "not slow and not browser and not postgres"'`), the
# `exogait serve` processes and their workers counted too (coverage's patch = subprocess).
# The folders by path: --cov=exogait would leave out every module no test imports.
COVERAGE_DIR   := $(VENV)/coverage
COVERAGE_TESTS ?=
coverage: install-test browser
	@mkdir -p $(COVERAGE_DIR)
	@printf '[run]\npatch =\n    subprocess\n    _exit\nsigterm = true\ndata_file = %s\n' \
	  "$(abspath $(COVERAGE_DIR))/.coverage" > $(COVERAGE_DIR)/coveragerc
	$(PYTEST) $(COVERAGE_TESTS) --cov-config=$(COVERAGE_DIR)/coveragerc \
	  $(foreach layer,models sessions web server,--cov=$(CURDIR)/$(layer)) \
	  --cov-report=term-missing:skip-covered --cov-report=html:$(COVERAGE_DIR)/html

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
