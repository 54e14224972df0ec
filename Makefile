# trajbench — every set-up step lives here, so a fresh clone needs only `make bench` / `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: bench test lint baseline bench-speed clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev,dask]"
	touch $(STAMP)

bench: $(STAMP)
	$(PY) -m bench run --config bench/default.toml

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(PY) -m ruff check .

# Speed comparison side by side in one process (pytest-benchmark); not part of `make test`.
bench-speed: $(STAMP)
	$(PY) -m pytest bench/test_speed.py --benchmark-enable --benchmark-only -p no:cacheprovider

# Refresh the committed optimality-gap baseline deliberately.
baseline: $(STAMP)
	$(PY) -m bench baseline --write results/baseline.csv

clean:
	rm -rf $(VENV) .pytest_cache
