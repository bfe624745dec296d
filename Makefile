# From a fresh clone: `make install` (set up only), `make demo` and `make test` (README "Quick start").
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint format bench clean

# The install's ~15,000 modules are not byte-compiled up front (pip would take about a minute
# on one core): the ~2,400 that cosil, its tests and reports import are compiled once, when
# first imported. So make's commands write bytecode even where PYTHONDONTWRITEBYTECODE is set;
# with it, every process would compile again each module it imports.
unexport PYTHONDONTWRITEBYTECODE

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --no-compile -e ".[dev]"
	touch $(STAMP)

# Set up only: the venv with cosil (editable) and its development tools; nothing runs.
install: $(STAMP)
	@echo "installed: $(BIN)/cosil (source $(BIN)/activate to type cosil)"

DEMO_RUN := runs/quick-halfcheetah

# A short co-design of HalfCheetah (the quick preset, about a quarter of an hour on 2 cores),
# then its report. Running it again continues or re-reports the same run.
demo: $(STAMP)
	@if [ -d $(DEMO_RUN) ]; then $(BIN)/cosil resume $(DEMO_RUN); \
	else $(BIN)/cosil train halfcheetah --method cosil --preset quick --out $(DEMO_RUN); fi
	$(BIN)/cosil report $(DEMO_RUN) --out $(DEMO_RUN)/report
	@echo "results: $(DEMO_RUN)/ (open $(DEMO_RUN)/report/index.html)"

# Whole modules per worker (their module fixtures run once), in conftest's order (slow first).
PYTEST_PARALLEL := -n auto --maxprocesses 4 --dist loadscope --no-loadscope-reorder

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q $(PYTEST_PARALLEL)

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

bench: $(STAMP)
	$(BIN)/python benchmarks/envs.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
