# Two entry points (see README): `make paper` runs the main job, `make test` runs the tests.
# Both create the virtual environment from pyproject.toml on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

.PHONY: paper test bench install
install: $(BIN)/.installed

paper: $(BIN)/.installed
	$(BIN)/quadcosim inprocess --json results/inprocess/metrics.json

test: $(BIN)/.installed
	$(BIN)/ruff check --output-format concise .
	$(BIN)/python -m pytest

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_models.py
