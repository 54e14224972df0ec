"""A sweep's [[paths]] entries: a user's CSV path (or a fixture with limits of its own) is a
problem like a fixture -- the same rows as the fixture it equals, a reference key and a resume
that follow the CSV's content, one line naming the file and key for every bad input -- and
full.toml's jerk problem is run by the third-order solvers only, each row under its jmax."""

from __future__ import annotations

import numpy as np
import pytest
from run_folder import one_row_run

from bench import ROOT
from bench.cli import main
from bench.judge.optimum import reference_key
from bench.store.table import ResultsError
from bench.sweep.config import ConfigError, load_config
from bench.sweep.runner import make_problem, row_task, run_sweep
from paths import get_fixture, write_path_csv
from solvers import REGISTRY

THIRD = {"socp3-clarabel", "copp-topp3-socp", "copp-topp3-lp", "copp-copp3-socp"}


def _line_csv(tmp_path, name="line.csv", rows=11, bend=0.0):
    """The line fixture's points at `rows` equally spaced s (collinear), the middle one moved
    `bend` metres in z (0: the line itself)."""
    pts = get_fixture("line")(np.linspace(0, 1, rows))
    pts[rows // 2, 2] += bend
    f = tmp_path / name
    write_path_csv(f, pts)
    return f


def _config(tmp_path, body: str, head: str = "kappas = [1.0]\n") -> str:
    f = tmp_path / "c.toml"
    f.write_text(head + "[reference]\ngrid = 40\nsecond_grid = 40\n" + body)
    return str(f)


SAME_AS_LINE = """[solvers.socp-clarabel]
grids = [40]
[solvers.toppra]
grids = [40]
[[paths]]
name = "csv-line"
csv = "line.csv"
interp = "quintic"
[[paths]]
name = "line-jerk"
fixture = "line"
limits = {jmax = 20000.0}
solvers.socp3-clarabel = {grids = [40]}
[[paths]]
name = "csv-line-jerk"
csv = "line.csv"
interp = "quintic"
limits = {jmax = 20000.0}
solvers.socp3-clarabel = {grids = [40]}
"""


def test_a_collinear_quintic_csv_gives_the_line_fixtures_rows(tmp_path):
    """The quintic through collinear rows is the line itself, so its rows (second order, and
    third order under a jerk limit) are the line fixture's to solver tolerance."""
    _line_csv(tmp_path)
    cfg = load_config(_config(tmp_path, SAME_AS_LINE, head='fixtures = ["line"]\n'))
    rows = {}
    for t in cfg.tasks():
        row = row_task(t, 1)[0]
        rows[(t["fixture"], t["solver"])] = row
    assert set(rows) == {("line", "socp-clarabel"), ("line", "toppra"), ("csv-line", "socp-clarabel"),
                         ("csv-line", "toppra"), ("line-jerk", "socp3-clarabel"),
                         ("csv-line-jerk", "socp3-clarabel")}
    for csv_fx, fx in (("csv-line", "line"), ("csv-line-jerk", "line-jerk")):
        for (f, solver), row in rows.items():
            if f != fx:
                continue
            mine = rows[(csv_fx, solver)]
            assert row["status"] == mine["status"] == "optimal", (solver, row, mine)
            assert mine["cost"] == pytest.approx(row["cost"], rel=1e-7), (solver, fx)
    # the jerk limit binds, and the referee checked it
    jerk = rows[("csv-line-jerk", "socp3-clarabel")]
    assert jerk["cost"] > 1.2 * rows[("csv-line", "socp-clarabel")]["cost"]
    assert jerk["max_jerk_ratio"] == pytest.approx(1, abs=1e-3)


CSV_ENTRY = """[solvers.socp-clarabel]
grids = [40]
[[paths]]
name = "p"
csv = "line.csv"
interp = "{interp}"
"""


def _key(cfg) -> str:
    (fx, lim, spec, grid, second), = cfg.problems()
    return reference_key(make_problem(fx, 1.0, lim, spec), grid, second)


def test_editing_the_csv_or_its_interp_changes_the_reference_key_and_refuses_a_resume(tmp_path):
    f = _line_csv(tmp_path)
    toml = _config(tmp_path, CSV_ENTRY.format(interp="quintic"))
    cfg = load_config(toml)
    key = _key(cfg)
    assert _key(load_config(toml)) == key  # the same file: the same key
    # a run of it, with a row, to resume
    out = one_row_run(tmp_path / "run", cfg, solver="socp-clarabel", fixture="p", grid=40)
    # the same numbers written with other digits: other bytes, so another key (content hashed)
    f.write_text(f.read_text().replace("0.000000000000", "0.0"))
    edited = load_config(toml)
    assert _key(edited) != key
    # a row moved off the line: another path, another key; the resume is refused, naming paths
    _line_csv(tmp_path, bend=1e-3)
    edited = load_config(toml)
    assert _key(edited) != key
    with pytest.raises(ResultsError) as e:
        run_sweep(edited, out, resume=True, quiet=True, cache_dir=tmp_path / "cache")
    assert "differs in paths)" in str(e.value)
    # the interpolant: on these rows the cubic and the quintic differ, and so do their keys
    cubic = load_config(_config(tmp_path, CSV_ENTRY.format(interp="cubic")))
    assert _key(cubic) != _key(edited)


def test_a_row_is_rebuilt_from_the_csv_text_read_when_the_config_was(tmp_path):
    """The CSV's text travels with each task: a file edited or removed after the sweep started
    changes none of its rows."""
    f = _line_csv(tmp_path)
    cfg = load_config(_config(tmp_path, CSV_ENTRY.format(interp="quintic")))
    before = row_task(cfg.tasks()[0], 1)[0]
    f.unlink()
    after = row_task(cfg.tasks()[0], 1)[0]
    assert before["status"] == after["status"] == "optimal"
    assert before["cost"] == after["cost"]


GOOD = {"name": '"p"', "csv": '"line.csv"', "interp": '"quintic"'}


def _entry(**keys) -> str:
    body = "[solvers.socp-clarabel]\ngrids = [40]\n[[paths]]\n"
    return body + "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None)


BAD = {  # the entry's keys -> what the one line must name besides the config file
    "missing csv": ({"csv": None}, "paths.p: give exactly one of csv"),
    "csv and fixture": ({"fixture": '"line"'}, "paths.p: give exactly one of csv"),
    "bad interp": ({"interp": '"septic"'}, "paths.p.interp must be one of cubic, quintic"),
    "unknown robot": ({"robot": '"r2d2"'}, "paths.p.robot: unknown robot 'r2d2'"),
    "unknown key": ({"colour": '"red"'}, "unknown key 'paths.p.colour'"),
    "file not found": ({"csv": '"nope.csv"'}, "paths.p.csv: "),
    "a CSV error": ({"csv": '"bad.csv"'}, "paths.p.csv: {tmp}/bad.csv: line 3: column y is not a number"),
    "jerk on a cubic": ({"interp": '"cubic"', "limits": "{jmax = 5000.0}"},
                        'paths.p.limits.jmax needs a C3 path'),
    "a lone jmin": ({"limits": "{jmin = -5000.0}"}, "paths.p.limits.jmin needs paths.p.limits.jmax"),
    "a fixture's name": ({"name": '"arch"'}, "paths.arch.name: 'arch' is a built-in fixture's name"),
    "bad name": ({"name": '"a b"'}, "paths[1].name must be a name"),
    "smooth not positive": ({"smooth": "-1.0"}, "paths.p.smooth must be a positive number"),
    "interp on a fixture": ({"csv": None, "fixture": '"arch"'}, "paths.p.interp applies to a csv path"),
    "unknown solver": ({"solvers": '{ipopt9 = {grids = [40]}}'}, "paths.p.solvers: unknown solver 'ipopt9'"),
    "unknown fixture": ({"csv": None, "interp": None, "fixture": '"moon"'},
                        "paths.p.fixture: unknown fixture 'moon'"),
    "unreachable": ({"csv": '"far.csv"'}, "paths.p.csv: {tmp}/far.csv"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_each_bad_entry_exits_2_with_one_line_naming_the_file_and_key(tmp_path, capsys, case):
    _line_csv(tmp_path)
    (tmp_path / "bad.csv").write_text("x,y,z\n0,0,-0.4\n0.01,abc,-0.4\n0.02,0,-0.4\n0.03,0,-0.4\n")
    write_path_csv(tmp_path / "far.csv", np.linspace([0, 0, -0.4], [3, 0, -0.4], 8))
    change, want = BAD[case]
    toml = _config(tmp_path, _entry(**{**GOOD, **change}))
    assert main(["run", "--config", toml, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"trajbench: error: {toml}: "), err
    assert want.format(tmp=tmp_path) in err[0], err
    assert not (tmp_path / "out").exists()


def test_csv_paths_are_relative_to_the_config_files_folder(tmp_path, monkeypatch):
    sub = tmp_path / "cfg"
    sub.mkdir()
    _line_csv(sub)
    monkeypatch.chdir(tmp_path)  # not where the CSV is
    cfg = load_config(_config(sub, CSV_ENTRY.format(interp="quintic")))
    assert cfg.paths[0]["path"]["file"] == str(sub / "line.csv")


def test_fixtures_option_selects_entries_and_a_file_with_entries_runs_only_them(tmp_path):
    _line_csv(tmp_path)
    toml = _config(tmp_path, CSV_ENTRY.format(interp="quintic"))
    assert {t["fixture"] for t in load_config(toml).tasks()} == {"p"}  # no default fixtures
    assert {t["fixture"] for t in load_config(toml, {"fixtures": ["p", "arch"]}).tasks()} == \
        {"p", "arch"}
    assert {t["fixture"] for t in load_config(toml, {"fixtures": ["arch"]}).tasks()} == {"arch"}
    with pytest.raises(ConfigError, match="--solvers"):
        load_config(toml, {"solvers": ["socp3-clarabel"]})


FULL = "bench/configs/full.toml"


def test_full_toml_jerk_problem_has_rows_of_the_third_order_solvers_only_each_with_jmax():
    cfg = load_config(ROOT / FULL)
    jerk = [t for t in cfg.tasks() if t["limits"].get("jmax") is not None]
    assert jerk and {t["fixture"] for t in jerk} == {"arch-jerk"}
    assert {t["solver"] for t in jerk} == THIRD
    assert all(REGISTRY[s].supports.jerk_limits for s in THIRD)
    assert all(t["limits"] == {"jmax": 5000.0} for t in jerk)
    assert not [t for t in cfg.tasks() if t["fixture"] == "arch-jerk" and t["solver"] not in THIRD]
    assert {t["kappa"] for t in jerk} == set(cfg.kappas)
    # no second-order solver's row anywhere has a jerk limit it would drop
    assert all(REGISTRY[t["solver"]].supports.jerk_limits for t in cfg.tasks() if t["limits"].get("jmax"))


def test_full_toml_jerk_limit_binds():
    """arch-jerk's third-order optimum is slower than the arch's second-order one by a clear
    margin, and its row is checked against the jerk limit by the referee."""
    cfg = load_config(ROOT / FULL, {"fixtures": ["arch", "arch-jerk"], "grids": [100],
                                    "kappas": [1.0], "solvers": ["socp-clarabel", "socp3-clarabel"]})
    rows = {t["fixture"]: row_task(t, 1)[0] for t in cfg.tasks()}
    second, third = rows["arch"], rows["arch-jerk"]
    assert second["status"] == third["status"] == "optimal"
    assert third["cost"] > 1.5 * second["cost"], (third["cost"], second["cost"])
    assert third["max_jerk_ratio"] == pytest.approx(1, abs=1e-3)
    assert second["max_jerk_ratio"] is None  # no jerk limit on the second-order problem


def test_entries_with_solvers_of_their_own_need_no_sweep_solvers_and_only_problems_with_rows_count(
        tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[[paths]]\nname = "a"\nfixture = "arch"\nsolvers.toppra = {grids = [40]}\n')
    cfg = load_config(f)
    assert [(t["fixture"], t["solver"]) for t in cfg.tasks()] == [("a", "toppra")]
    with pytest.raises(ConfigError, match="no \\[solvers.NAME\\] tables for fixtures arch"):
        load_config(f, {"fixtures": ["arch", "a"]})  # arch would have no rows
    # narrowed to the jerk problem's solvers, full.toml's fixtures have no rows and no reference
    full = load_config(ROOT / FULL, {"solvers": ["socp3-clarabel"]})
    assert [p[0] for p in full.problems()] == ["arch-jerk"]
    assert {t["fixture"] for t in full.tasks()} == {"arch-jerk"}
