# drca-gcs: every target installs what it needs into .venv from the package registries.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/drca-gcs sim missions/scenario4_four_vehicle.mission --lockstep --log-dir logs
	$(BIN)/drca-gcs plot logs/scenario4_four_vehicle.mcap --out logs/scenario4_plots

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python bench/drca_tick.py --write BENCHMARKS.md

clean:
	rm -rf $(VENV) logs .pytest_cache .hypothesis
