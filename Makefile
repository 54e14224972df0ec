# trajbench — every set-up step lives here, so a fresh clone needs only `make bench` / `make test`.
# Dependencies come from requirements.lock (every package pinned with its hashes, transitive ones
# and the build backend included); `make lock` refreshes it from pyproject.toml.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
LOCK   := requirements.lock

.PHONY: bench bench-full test test-all test-docs-long lint baseline bench-speed mutate lock clean references

# uv installs the lock several times faster than pip (docs/benchmarks.md); uv itself comes from the
# lock too, pinned and hashed, installed by pip.  Hashes are required either way; where uv cannot
# be used, pip installs the same lock.  uv compiles no bytecode (pip compiles all 10,000 files):
# Python writes it for the modules a run imports, a sixth of them, which it cannot do under
# PYTHONDONTWRITEBYTECODE -- then every process would import from source, seconds each time.
unexport PYTHONDONTWRITEBYTECODE
UV     := $(VENV)/bin/uv
UV_PIP := $(UV) pip install --quiet --python $(PY) --no-deps
# Optional backends, each installed on its own: a machine the lock has no wheel for (drake 1.51.1
# ships manylinux_2_34 and macOS wheels only) loses that backend's solvers, not the whole set-up.
# drake pins mosek, so the two install together.
OPTIONAL := drake|mosek ruckig
$(STAMP): $(LOCK) pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	sed -n '/^uv==/,/^[^ ]/p' $(LOCK) | grep -E '^(uv==| +--hash=)' > $(VENV)/uv.lock.txt
	$(PY) -m pip install --quiet --require-hashes --no-deps -r $(VENV)/uv.lock.txt
	awk '/^[^ #]/{s = ($$0 ~ /^($(subst $() ,|,$(OPTIONAL)))==/)} !s' $(LOCK) > $(VENV)/core.lock.txt
	$(UV_PIP) --require-hashes -r $(VENV)/core.lock.txt \
	    || $(PY) -m pip install --quiet --require-hashes --no-deps -r $(VENV)/core.lock.txt
	for pkg in $(foreach g,$(OPTIONAL),'$(g)'); do \
	    awk "/^[^ #]/{s = (\$$0 ~ /^($$pkg)==/)} s" $(LOCK) > $(VENV)/optional.lock.txt; \
	    $(UV_PIP) --require-hashes -r $(VENV)/optional.lock.txt \
	    || echo "note: $$pkg could not be installed from the lock here (above: why); the solvers that need it are UNAVAILABLE (trajbench list)"; \
	done
	$(UV_PIP) --no-build-isolation -e . || $(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	touch $(STAMP)

# `make bench`: the first look, a minute on two cores; `make bench-full`: three grids per family.
# Both run their rows on two cores; `JOBS=1` runs them one at a time (docs/benchmarks.md).
bench: $(STAMP)
	$(PY) -m bench run --config bench/configs/default.toml $(if $(JOBS),--jobs $(JOBS))

bench-full: $(STAMP)
	$(PY) -m bench run --config bench/configs/full.toml $(if $(JOBS),--jobs $(JOBS))

# Two tiers on TEST_JOBS workers (pytest-xdist; tests that share a scheduler, a port or a file run
# on one worker, by their xdist_group: docs/testing.md).  `make test`: the developer's tier, every
# kind of test but the slow ones, minutes; `make test-all`: everything (CI runs it).
TEST_JOBS ?= 2
PYTEST    := $(PY) -m pytest -n $(TEST_JOBS) --dist loadgroup
test: $(STAMP)
	$(PYTEST) -m "not slow"

test-all: $(STAMP)
	$(PYTEST)

# the docs' long runs (`sh long` blocks: the full suites and studies whose times the docs state);
# an hour and more, not part of test-all
test-docs-long: $(STAMP)
	TRAJBENCH_LONG_DOCS=1 $(PY) -m pytest tests/test_documented_commands.py -k long_commands

lint: $(STAMP)
	$(PY) -m ruff check .

# Speed comparison side by side in one process (pytest-benchmark): every file of tests/speed/, each
# writing its reports/speed_*.md (idp against the convex solvers at matched accuracy, idp's guide,
# ra-certified against its peers, socp3-clarabel against copp-topp3-socp); not part of `make test`.
bench-speed: $(STAMP)
	$(PY) -m pytest tests/speed --benchmark-enable -p no:cacheprovider

# Mutation testing of the judge, compare, the DP core, idp, the conic builder and the DELTA's path
# dynamics (mutmut), and of dp_core's and idp's numba kernels (tests/mutate_kernels.py: mutmut
# skips decorated functions), each against its own tests, in scratch copies under $(MUTATE_DIR);
# hours on two cores, not part of `make test`.  One target: `make mutate TARGETS=dp_kernels`.
MUTATE_DIR ?= /tmp/trajbench-mutate
mutate: $(STAMP)
	MUTATE_DIR=$(MUTATE_DIR) $(PY) tests/mutate.py $(TARGETS)

# Recompute the references shipped for the default and the full sweep (bench/references) after a change to a
# model, path, limit, the referee or a reference solver; tests/test_shipped_references.py fails
# until they are current.  Minutes on two cores.
references: $(STAMP)
	rm -f bench/references/*.json
	$(PY) -c "from bench.sweep.config import load_config; from bench.sweep.runner import \
	    references; from bench.judge.optimum import SHIPPED; \
	    [references(load_config(f'bench/configs/{c}.toml', {}), SHIPPED) for c in ('default', 'full')]"

# Refresh the committed optimality-gap baseline deliberately.
baseline: $(STAMP)
	$(PY) -m bench baseline --write results/baseline.csv --write-robustness results/robustness_baseline.csv

# Re-resolve every pin from pyproject.toml (needs the network); commit the new lock with the change.
# One universal lock: the same pins on every OS, per Python minor version.  The build backend
# (hatchling, editables) is locked too, because the project installs without build isolation.
lock: $(STAMP)
	printf "hatchling\neditables\n" | $(VENV)/bin/uv pip compile pyproject.toml - --extra dev --extra dask --extra drake --extra ruckig \
	    --universal --python-version 3.11 --generate-hashes --no-header --quiet -o $(LOCK)

clean:
	rm -rf $(VENV) .pytest_cache
