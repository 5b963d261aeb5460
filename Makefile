# The README's Quick start: `make demo` (set up + main job) and `make test` (set up + tests).
VENV ?= .venv
PYTHON ?= python3
BIN = $(VENV)/bin

.PHONY: setup demo test lint bench

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $@

demo: setup
	$(BIN)/racer demo

test: setup
	$(BIN)/ruff check kobuki onboard offline tests benches
	$(BIN)/python -m pytest -q

bench: setup
	for b in benches/bench_*.py; do $(BIN)/python $$b || exit 1; done
