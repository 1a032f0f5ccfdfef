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

# The paper's scenario through the three FMUs (built on the way), nominal and with the plant's
# inertia at +20 % and -20 %, then the linear stability report: results/ and results/report/.
paper: $(BIN)/.installed
	$(BIN)/quadcosim run scenarios/paper.toml
	$(BIN)/quadcosim run scenarios/paper-inertia-plus20.toml
	$(BIN)/quadcosim run scenarios/paper-inertia-minus20.toml
	$(BIN)/quadcosim report

test: $(BIN)/.installed
	$(BIN)/ruff check --output-format concise .
	$(BIN)/python -m pytest

bench: $(BIN)/.installed
	$(BIN)/python bench/bench_models.py
