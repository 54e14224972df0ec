# trajbench — every set-up step lives here, so a fresh clone needs only `make bench` / `make test`.
# Dependencies come from requirements.lock (every package pinned with its hashes, transitive ones
# and the build backend included); `make lock` refreshes it from pyproject.toml.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
LOCK   := requirements.lock

.PHONY: bench test lint baseline bench-speed mutate lock clean

$(STAMP): $(LOCK) pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	touch $(STAMP)

bench: $(STAMP)
	$(PY) -m bench run --config bench/configs/default.toml

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(PY) -m ruff check .

# Speed comparison side by side in one process (pytest-benchmark), reports/speed_idp.md (idp
# against the convex solvers at matched accuracy) and reports/speed_third.md (socp3-clarabel
# against copp-topp3-socp); not part of `make test`.
bench-speed: $(STAMP)
	$(PY) -m pytest tests/speed/test_speed.py tests/speed/test_speed_third.py --benchmark-enable -p no:cacheprovider

# Mutation testing (mutmut) of the judge, compare, the DP core, idp, the conic builder and the
# DELTA's path dynamics, each against its own tests, in scratch copies under $(MUTATE_DIR); hours
# on two cores, not part of `make test`.  One target: `make mutate TARGETS=referee`.
MUTATE_DIR ?= /tmp/trajbench-mutate
mutate: $(STAMP)
	MUTATE_DIR=$(MUTATE_DIR) $(PY) tests/mutate.py $(TARGETS)

# Refresh the committed optimality-gap baseline deliberately.
baseline: $(STAMP)
	$(PY) -m bench baseline --write results/baseline.csv --write-robustness results/robustness_baseline.csv

# Re-resolve every pin from pyproject.toml (needs the network); commit the new lock with the change.
# One universal lock: the same pins on every OS, per Python minor version.  The build backend
# (hatchling, editables) is locked too, because the project installs without build isolation.
lock: $(STAMP)
	printf "hatchling\neditables\n" | $(VENV)/bin/uv pip compile pyproject.toml - --extra dev --extra dask \
	    --universal --python-version 3.11 --generate-hashes --no-header --quiet -o $(LOCK)

clean:
	rm -rf $(VENV) .pytest_cache
