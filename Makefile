# Two entry points for a new user: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out/paper

.PHONY: run test serve lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test,app]"
	touch $@ $(VENV)/.installed $(VENV)/.installed-app

$(VENV)/.installed-app: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[app]"
	touch $@ $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/cempack paper --out $(OUT)

# the web app on http://127.0.0.1:8000/, its state in ./cempack-project (docs/app.md)
serve: $(VENV)/.installed-app
	$(BIN)/cempack serve

test: $(VENV)/.installed-test
	$(BIN)/python -m ruff check src tests benchmarks
	$(BIN)/python -m pytest

lint: $(VENV)/.installed-test
	$(BIN)/python -m ruff check src tests benchmarks
	$(BIN)/python -m ruff format --check src tests benchmarks

# every performance benchmark, one after the other: benchmarks/results/bench.json and bench.md
bench: $(VENV)/.installed
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) out benchmarks/results .pytest_cache
