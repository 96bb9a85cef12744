# rotorid: every target sets up its own virtual environment first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install reproduce smoke test test-fast bench lint clean clean-cache

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

## The whole paper case, end to end.
reproduce: $(STAMP)
	$(BIN)/rotorid run --config configs/paper.yaml

## The same pipeline on a short run (CI).
smoke: $(STAMP)
	$(BIN)/rotorid run --config configs/smoke.yaml --quiet

## The full test suite.
test: $(STAMP)
	$(BIN)/python -m pytest -q

## Without the slow physics verifications.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

bench: $(STAMP)
	@for b in bench/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

lint: $(STAMP)
	$(BIN)/ruff check rotorid tests bench
	$(BIN)/mypy rotorid

## numba caches only: numba does not notice an edited kernel in another module.
clean-cache:
	find rotorid -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) data/runs .pytest_cache .ruff_cache .mypy_cache
