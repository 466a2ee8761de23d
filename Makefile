# Two commands on a fresh machine: `make reproduce` (the paper, ours beside theirs) and `make test`.
# Setup installs `.[dev]`: the core and every extra (viewer, report, sweep, MJCF, notebooks).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup reproduce quick test bench urdf lint typecheck clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)

reproduce: $(STAMP)
	$(BIN)/handpinch reproduce

quick: $(STAMP)
	$(BIN)/handpinch reproduce --quick

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

urdf: $(STAMP)
	$(BIN)/handpinch build

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(MAKE) typecheck

typecheck: $(STAMP)
	$(BIN)/mypy

clean:
	rm -rf $(VENV) report .pytest_cache .hypothesis .mypy_cache
