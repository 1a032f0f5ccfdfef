# Two entry points (see README): `make paper` runs the main job, `make test` runs the tests.
# Both create the virtual environment from pyproject.toml on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

# The C sources built by pip install (the models' kernels, the orchestrator's helper) are
# prerequisites too: editing one reinstalls, so the in-process loop never runs a stale library.
$(BIN)/.installed: pyproject.toml $(wildcard models/native/*.c models/native/*.h) \
		$(wildcard fmus/shim/*.c fmus/shim/*.h) orchestrator/_speedups.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

.PHONY: paper test bench install chromium native-toolchain
install: $(BIN)/.installed

# The interactive pages' tests (tests/browser.py) load them in Debian's Chromium. Installed
# here when it is missing, as root (CI is root on a fresh Debian machine); a machine that has
# it spends no time here. Without it, and not as root, apt-get fails and so does make test.
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "make: installing Debian's chromium for the page tests (apt-get)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium \
	    >/dev/null; }

# The native FMUs' Windows binaries are cross-compiled with mingw-w64, and their from-source
# test builds sources/ with FMPy's CMake project (tests/fmus/test_native.py): Debian's
# gcc-mingw-w64-x86-64 and cmake, installed here when missing, as for chromium.
native-toolchain:
	@command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 && command -v cmake >/dev/null 2>&1 || { \
	  echo "make: installing Debian's gcc-mingw-w64-x86-64 and cmake for the native FMUs (apt-get)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    gcc-mingw-w64-x86-64 cmake >/dev/null; }

# The native FMUs' host tests (tests/fmus/test_native_hosts.py) build the Modelica Association's
# fmusim from third_party/fmusim/ against Debian's libraries and run the Windows binaries under
# Wine: Debian's wine64, libsundials-dev, libxml2-dev, zlib1g-dev and libminizip-dev,
# installed here when any is missing, as for chromium.
NATIVE_HOST_PACKAGES := wine64 libsundials-dev libxml2-dev zlib1g-dev libminizip-dev
.PHONY: native-hosts
native-hosts:
	@dpkg -s $(NATIVE_HOST_PACKAGES) >/dev/null 2>&1 || { \
	  echo "make: installing Debian's $(NATIVE_HOST_PACKAGES) for the native FMUs' host tests (apt-get)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    $(NATIVE_HOST_PACKAGES) >/dev/null; }

# The paper's scenario through the three FMUs (built on the way), nominal and with the plant's
# inertia at +20 % and -20 %, then the linear stability report: results/ and results/report/.
paper: $(BIN)/.installed
	$(BIN)/quadcosim run scenarios/paper.toml
	$(BIN)/quadcosim run scenarios/paper-inertia-plus20.toml
	$(BIN)/quadcosim run scenarios/paper-inertia-minus20.toml
	$(BIN)/quadcosim report

# The tests run on TEST_WORKERS pytest-xdist workers, a test file each at a time (its
# module-scoped fixtures made once), the longest files first (tests/conftest.py LONG_FILES):
# 12-13 minutes on 2 cores against 15-16 in one process. One worker per core this process may
# use (nproc), at most 2: on one core a second worker doubles the load of tests that already
# use both (kill campaigns, Dask clusters) and their clusters' start then times out.
# TEST_WORKERS=0 runs them in this process.
TEST_WORKERS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); [ "$$n" -gt 2 ] && n=2; echo $$n)
test: $(BIN)/.installed chromium native-toolchain native-hosts
	$(BIN)/ruff check --output-format concise .
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

# One command for the speed of every layer and of each FMU flavour (docs/performance.md);
# bench_campaign.py and bench_memory.py measure campaigns and memory.
bench: $(BIN)/.installed
	$(BIN)/python bench/bench_speed.py
	$(BIN)/python bench/bench_flavours.py

# The API page (Sphinx with numpydoc, docs/api/): build/docs/api/html/index.html. Warnings are
# errors and every cross-reference must resolve (-W -n), as tests/core/test_examples.py builds it.
.PHONY: docs examples
docs: $(BIN)/.installed
	$(BIN)/python -m sphinx -W --keep-going -n -q -b html -d build/docs/api/doctrees \
	  docs/api build/docs/api/html
	@echo "make: the API page is build/docs/api/html/index.html"

# The notebooks of examples/, executed as the tests execute them: the executed copies (with
# their figures) and each one's run time (run-times.json) go to build/examples/.
examples: $(BIN)/.installed
	$(BIN)/python -m pytest -q tests/core/test_examples.py -k notebook
