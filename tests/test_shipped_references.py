"""The references shipped in bench/references: the default sweep's are all there and used as they
are, and an entry is never used for a problem or code it was not made from (a changed limit, path
or model file misses it) nor when its checksum fails."""

import json
import shutil

import pytest

from bench import ROOT
from bench.judge import optimum
from bench.judge.optimum import SHIPPED, get_reference, reference_key
from bench.judge.row import solve_and_judge
from bench.sweep.config import load_config
from bench.sweep.runner import make_problem

GRID, SECOND = 100, 200  # small references for the invalidation tests: a second each


def _no_compute(*args, **kwargs):
    raise AssertionError("a reference was recomputed although a valid entry is shipped")


@pytest.mark.parametrize("config", ["default.toml", "full.toml"])
def test_every_default_reference_is_shipped_current_and_used_as_is(config, tmp_path, monkeypatch):
    """Fails after a change to a model, path, referee or reference solver until `make references`
    ships the new entries: a fresh clone would otherwise spend minutes recomputing them.  Both
    `make bench` and `make bench-full` find theirs."""
    cfg = load_config(ROOT / "bench" / "configs" / config, {})
    monkeypatch.setattr(optimum, "compute_reference", _no_compute)
    for fx in cfg.fixtures:
        for kappa in cfg.kappas:
            ref = get_reference(make_problem(fx, kappa, cfg.limits), fx, cfg.reference_grid,
                                cfg.second_grid, cache_dir=tmp_path)
            assert ref["source"] == "shipped", (fx, kappa)
            assert ref["fixture"] == fx and ref["kappa"] == kappa and not ref["flagged"]
    assert not list(tmp_path.iterdir())  # nothing written to the cache


def test_a_shipped_cost_is_the_optimum_a_second_method_finds():
    """The shipped number is an optimum, not any number with a valid checksum: TOPP-RA on its own
    grid of 800 segments (minimum time, kappa = 1) lands within 0.5 % above it."""
    cfg = load_config(ROOT / "bench" / "configs" / "default.toml", {})
    problem = make_problem("arch", 1.0, cfg.limits)
    key = reference_key(problem, cfg.reference_grid, cfg.second_grid)
    shipped = json.loads((SHIPPED / f"{key}.json").read_text())["reference"]["cost"]
    row, _ = solve_and_judge(problem, "toppra", "arch", grid=800, warmup=False)
    assert row["feasible"] and 0 <= (row["cost"] - shipped) / shipped < 5e-3


@pytest.fixture
def shipped(tmp_path):
    """A shipped folder holding the arch reference at a small grid, and the problem it is for."""
    problem = make_problem("arch", 1.0)
    ship = tmp_path / "ship"
    made = get_reference(problem, "arch", GRID, SECOND, cache_dir=ship, shipped=None)
    assert made["source"] == "computed"
    return problem, ship, made


def test_the_shipped_entry_is_used_for_its_own_problem(shipped, tmp_path, monkeypatch):
    problem, ship, made = shipped
    monkeypatch.setattr(optimum, "compute_reference", _no_compute)
    ref = get_reference(problem, "arch", GRID, SECOND, cache_dir=tmp_path / "cache", shipped=ship)
    assert ref["source"] == "shipped" and ref["cost"] == made["cost"]


def test_a_changed_limit_misses_the_shipped_entry(shipped, tmp_path, capsys):
    problem, ship, made = shipped
    tighter = make_problem("arch", 1.0, {"vmax": float(problem.v_hi[0]) * 0.999})
    ref = get_reference(tighter, "arch", GRID, SECOND, cache_dir=tmp_path / "cache", shipped=ship)
    assert ref["source"] == "computed" and ref["key"] != made["key"]
    assert ref["cost"] >= made["cost"] * (1 - 1e-9)  # a tighter limit cannot make it faster
    err = capsys.readouterr().err
    assert "arch kappa=1: the shipped reference" in err and "recomputed" in err


@pytest.mark.parametrize("source", ["paths/fixtures.py", "robots/delta.py",
                                    "bench/judge/referee.py"])
def test_a_changed_path_or_model_file_misses_the_shipped_entry(shipped, tmp_path, monkeypatch,
                                                               source):
    """The key covers the code a reference comes from: in a copy of the checkout whose `source`
    gained one statement, the same problem's key differs and the shipped entry is not used (a
    comment alone does not move it: tests/test_source_key.py)."""
    problem, ship, made = shipped
    copy = tmp_path / "checkout"
    for pkg in ("bench", "solvers", "robots", "paths"):
        shutil.copytree(ROOT / pkg, copy / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.json"))
    monkeypatch.setattr(optimum, "ROOT", copy)
    assert reference_key(problem, GRID, SECOND) == made["key"]  # the copy as such changes nothing
    with open(copy / source, "a") as f:
        f.write("\nCHANGED = 1\n")
    assert reference_key(problem, GRID, SECOND) != made["key"]
    ref = get_reference(problem, "arch", GRID, SECOND, cache_dir=tmp_path / "cache", shipped=ship)
    assert ref["source"] == "computed"
    assert ref["cost"] == pytest.approx(made["cost"], rel=1e-9)  # same problem, recomputed


def test_a_damaged_shipped_entry_is_rejected_by_its_checksum(shipped, tmp_path, capsys):
    problem, ship, made = shipped
    f = ship / f"{made['key']}.json"
    entry = json.loads(f.read_text())
    entry["reference"]["cost"] *= 0.9  # still valid JSON, still the right key: a lower optimum
    f.write_text(json.dumps(entry))
    ref = get_reference(problem, "arch", GRID, SECOND, cache_dir=tmp_path / "cache", shipped=ship)
    assert ref["source"] == "computed" and ref["cost"] == pytest.approx(made["cost"], rel=1e-9)
    assert f"{f}: unusable cached reference (checksum mismatch" in capsys.readouterr().err
