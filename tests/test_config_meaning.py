"""Every key of a sweep's configuration is in its meaning (what a resume must share with the run
it continues), unless it is one of the few that say how a run is made.  The keys are taken from
the configuration class itself, so a key added to it later is checked without editing this test:
each is changed in turn, the run resumed, and the resume must be refused naming that key."""

import dataclasses
from pathlib import Path

import pytest
from run_folder import one_row_run

from bench.store.table import ResultsError
from bench.sweep.config import Config, load_config
from bench.sweep.runner import run_sweep

# how a run is made, not what its rows mean (docs/errors.md: a resume may change them), and where
# the configuration came from (its file's name and text: the keys above carry what it says)
HOW = {"repeat", "jobs", "timeout_s", "source", "raw"}
KEYS = sorted(f.name for f in dataclasses.fields(Config) if f.name not in HOW)
TOML = """
fixtures = ["arch"]
kappas = [1.0]
repeat = 1
[reference]
grid = 200
second_grid = 400
[solvers.toppra]
grids = [50]
"""


def _other(value):
    """A value of the same kind that means something else."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return value + 1
    if isinstance(value, list):
        return value + (value[:1] or ["other"])
    if isinstance(value, dict):
        return {**value, "other": [1]}
    return "other"  # a string, or None (no suite)


@pytest.fixture
def run(tmp_path) -> tuple[Config, Path]:
    f = tmp_path / "c.toml"
    f.write_text(TOML)
    cfg = load_config(f)
    return cfg, one_row_run(tmp_path / "run", cfg, solver="toppra", fixture="arch", grid=50)


def test_the_meaning_holds_every_key_of_the_configuration_but_how_a_run_is_made(run):
    cfg, _ = run
    assert sorted(cfg.meaning()) == KEYS
    assert "limits" in KEYS and "cases" in KEYS and "seed" in KEYS


@pytest.mark.parametrize("key", KEYS)
def test_a_resume_with_any_one_key_changed_is_refused_naming_it(run, tmp_path, key):
    cfg, out = run
    changed = dataclasses.replace(cfg, **{key: _other(getattr(cfg, key))})
    assert changed.meaning() != cfg.meaning(), key
    with pytest.raises(ResultsError) as e:
        run_sweep(changed, out, resume=True, quiet=True, cache_dir=tmp_path / "cache")
    assert f"differs in {key})" in str(e.value), str(e.value)


@pytest.mark.parametrize("key", sorted(HOW - {"source", "raw"}))
def test_how_a_run_is_made_may_change_on_resume(run, key):
    cfg, _ = run
    changed = dataclasses.replace(cfg, **{key: _other(getattr(cfg, key))})
    assert changed.meaning_hash() == cfg.meaning_hash()
