# The README's two commands: `make run` and `make test`. Both set everything up
# from nothing (virtual environment, pinned dependencies, the browser for the
# report test) and are safe to repeat.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: setup browser run quick test test-slow lint bench clean

# The installer: uv (itself from PyPI, into the environment; it installs the same pinned
# set as pip about twice as fast on a fresh machine, docs/performance.md), or pip with
# `make INSTALLER=pip ...`.
INSTALLER ?= uv

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
ifeq ($(INSTALLER),uv)
	$(BIN)/python -m pip install -q -c constraints.txt uv
	$(BIN)/uv pip install -q --python $(BIN)/python -c constraints.txt -e '.[all]'
else ifeq ($(INSTALLER),pip)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[all]'
else
	$(error INSTALLER must be uv or pip, not '$(INSTALLER)')
endif
	touch $(STAMP)

setup: $(STAMP)

# Debian's chromium for the report's browser test (the machine cannot download
# a browser build of its own).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian's chromium for the report test"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || { echo "could not install chromium (need root and Debian's package mirror)"; exit 1; }; }

run: setup
	$(BIN)/cyclopt run

quick: setup
	$(BIN)/cyclopt run --quick

# The lint and type gate runs first: a finding fails `make test` (and CI).
test: setup browser lint
	$(BIN)/python -m pytest -n 2 -q $(PYTEST_ARGS)

test-slow: setup browser
	$(BIN)/python -m pytest -q -m slow $(PYTEST_ARGS)

# Static checks (ruff, mypy, the import-layer contract; configured in pyproject.toml); part of `make test`.
lint: setup
	$(BIN)/ruff check src tests bench
	MYPYPATH=src $(BIN)/mypy
	$(BIN)/lint-imports

bench: setup
	$(BIN)/python bench/kernel.py
	$(BIN)/python bench/workspace.py
	$(BIN)/python bench/objective.py

clean:
	rm -rf $(VENV) out build *.egg-info
