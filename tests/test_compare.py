"""compare's rules one by one, each on one synthetic change to a copy of results/baseline.csv, and
the `bench baseline` command end to end (--write, exit 1 on a worsened row, 0 on an equal one)."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from bench.cli import main
from bench.store.compare import compare
from bench.store.table import ResultsError
from bench.sweep.runner import read_rows

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "results" / "baseline.csv"
OPT = "toppra|arch|1|100|"  # optimal, feasible, with a gap
UNSUP = "toppra|arch|0.5|100|"  # unsupported: no cost, no gap
TOL = 0.002


def consistent(r: dict, edit: dict) -> dict:
    """`edit` applied to row `r` as a run would have written it: a gap given alone moves the
    verified cost (an empty gap: a row without a reference, like a suite's), and the gap is what
    the cost and the reference give -- the reader recomputes it and refuses a row that differs."""
    r.update({k: str(v) for k, v in edit.items()})
    if "gap" in edit and "cost" not in edit:
        if r["gap"] in ("", "nan"):
            r["reference_cost"] = ""
        else:
            r["cost"] = repr(float(r["reference_cost"]) * (1 + float(r["gap"])))
    if r["cost"] and r["reference_cost"]:
        r["gap"] = repr((float(r["cost"]) - float(r["reference_cost"])) / float(r["reference_cost"]))
    elif r["gap"] != "nan":
        r["gap"] = ""
    return r


def write(dst: Path, edits: dict[str, dict] | None = None, drop: tuple[str, ...] = (),
          src: Path = BASELINE, raw: bool = False) -> Path:
    """A copy of a table (the committed baseline) with some fields of some rows changed (or rows
    dropped), the derived gap kept consistent unless `raw`."""
    rows = [r for r in read_rows(src) if r["key"] not in drop]
    for r in rows:
        edit = (edits or {}).get(r["key"], {})
        if raw:
            r.update({k: str(v) for k, v in edit.items()})
        elif edit:
            consistent(r, edit)
    with open(dst, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return dst


def row(key: str) -> dict:
    return next(r for r in read_rows(BASELINE) if r["key"] == key)


def worse_of(tmp_path, a_edits=None, b_edits=None, drop=()) -> list[str]:
    a = write(tmp_path / "a.csv", a_edits)
    b = write(tmp_path / "b.csv", b_edits, drop)
    return compare(a, b, TOL)[1]


def test_the_baseline_against_itself_is_not_worse(tmp_path):
    assert worse_of(tmp_path) == []


@pytest.mark.parametrize("status", ["inaccurate", "timeout", "infeasible", "unsupported", "failed"])
@pytest.mark.parametrize("a_repaired", [False, True], ids=["a-feasible", "a-repaired"])
def test_optimal_becoming_anything_else_is_worse(tmp_path, status, a_repaired):
    """Cost, gap and feasibility left as they were: the status alone must fail the row, whether A's
    row was feasible or repaired by the referee."""
    a = {OPT: {"feasible": False, "repair_scale": 0.97}} if a_repaired else None
    b = {OPT: {"status": status, **({"feasible": False} if a_repaired else {})}}
    worse = worse_of(tmp_path, a, b)
    assert worse == [f"{OPT}: status optimal -> {status}"]


@pytest.mark.parametrize("status", ["inaccurate", "timeout", "infeasible", "failed"])
def test_unsupported_becoming_a_failure_is_worse(tmp_path, status):
    worse = worse_of(tmp_path, None, {UNSUP: {"status": status}})
    assert worse == [f"{UNSUP}: status unsupported -> {status}"]


def test_unsupported_becoming_optimal_is_not_worse(tmp_path):
    r = row(OPT)
    fields = {k: r[k] for k in ("cost", "gap", "feasible", "travel_time", "repair_scale")}
    assert worse_of(tmp_path, None, {UNSUP: {"status": "optimal", "message": "", **fields}}) == []


def test_feasible_becoming_infeasible_with_the_status_unchanged_is_worse(tmp_path):
    worse = worse_of(tmp_path, None, {OPT: {"feasible": False, "repair_scale": 0.99}})
    assert worse == [f"{OPT}: became infeasible"]


def test_a_lost_gap_is_worse(tmp_path):
    assert worse_of(tmp_path, None, {OPT: {"gap": ""}}) == [f"{OPT}: gap lost"]


def test_a_gap_exactly_at_the_tolerance_passes_and_just_over_fails(tmp_path):
    """gap 0.001 -> 0.003 at tol 0.002 (a difference that rounds to 0.0019999999999999996) passes;
    1e-9 over it fails."""
    a = {OPT: {"gap": 0.001}}
    assert worse_of(tmp_path, a, {OPT: {"gap": 0.003}}) == []
    worse = worse_of(tmp_path, a, {OPT: {"gap": 0.003 + 1e-9}})
    assert len(worse) == 1 and worse[0].startswith(f"{OPT}: gap +0.1000% -> +0.3000%")


def test_without_gaps_the_verified_cost_decides(tmp_path):
    """Suite rows have no gap: a cost 10x as large must fail, one within tol_gap must pass."""
    cost = float(row(OPT)["cost"])
    a = {OPT: {"gap": ""}}
    worse = worse_of(tmp_path, a, {OPT: {"gap": "", "cost": 10 * cost}})
    assert len(worse) == 1 and worse[0].startswith(f"{OPT}: cost ") and "+900.0000%" in worse[0]
    assert worse_of(tmp_path, a, {OPT: {"gap": "", "cost": cost * (1 + TOL / 2)}}) == []
    assert len(worse_of(tmp_path, a, {OPT: {"gap": "", "cost": cost * (1 + 2 * TOL)}})) == 1
    assert worse_of(tmp_path, a, {OPT: {"gap": "", "cost": ""}}) == [f"{OPT}: cost lost"]


def test_a_row_missing_from_b_is_worse(tmp_path):
    assert worse_of(tmp_path, drop=(OPT,)) == [f"{OPT}: missing from B"]


@pytest.mark.parametrize("col, value", [("cost", 0), ("cost", -0.1), ("cost", "inf"),
                                        ("gap", -1.5), ("gap", "inf"), ("gap", "-inf")])
@pytest.mark.parametrize("side", ["a", "b"])
def test_physically_impossible_values_are_refused(tmp_path, capsys, col, value, side):
    a = write(tmp_path / "a.csv", {OPT: {col: value}} if side == "a" else None, raw=True)
    b = write(tmp_path / "b.csv", {OPT: {col: value}} if side == "b" else None, raw=True)
    bad = a if side == "a" else b
    with pytest.raises(ResultsError) as e:
        compare(a, b, TOL)
    msg = str(e.value)
    assert str(bad) in msg and OPT in msg and f"column {col}" in msg
    capsys.readouterr()
    assert main(["compare", str(a), str(b)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and OPT in err and col in err, err


# --- `bench baseline` end to end -----------------------------------------------------------------
ROBUST_BASELINE = ROOT / "results" / "robustness_baseline.csv"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """`python -m bench baseline --write --write-robustness` once (the small baseline sweep and
    the robustness subset, ~2-3 min): (sweep rows, robustness rows)."""
    d = tmp_path_factory.mktemp("baseline")
    out, robust = d / "fresh.csv", d / "fresh-robust.csv"
    res = subprocess.run([sys.executable, "-m", "bench", "baseline", "--write", str(out),
                          "--write-robustness", str(robust)], cwd=ROOT, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    assert f"baseline: rows written to {out}" in res.stdout
    assert f"robustness_baseline: rows written to {robust}" in res.stdout
    return out, robust


def test_baseline_write_stores_every_row_of_the_committed_baselines(fresh):
    for new, old in zip(fresh, (BASELINE, ROBUST_BASELINE), strict=True):
        assert {r["key"] for r in read_rows(new)} == {r["key"] for r in read_rows(old)}


@pytest.fixture
def swept(fresh, tmp_path, monkeypatch):
    """The command itself, its two sweeps replaced by the rows `fresh` already holds."""
    import bench.sweep.runner as runner

    def run_sweep(cfg, out, **_):
        out.mkdir(parents=True)
        (out / "results.csv").write_bytes(fresh[cfg.suite == "robustness"].read_bytes())
        return out

    monkeypatch.setattr(runner, "run_sweep", run_sweep)


def _gate(against, robust) -> list[str]:
    return ["baseline", "--against", str(against), "--against-robustness", str(robust)]


def test_baseline_exits_0_on_equal_tables(fresh, swept, capsys):
    assert main(_gate(*fresh)) == 0
    assert "WORSE" not in capsys.readouterr().out


def test_baseline_exits_1_on_a_worsened_row(fresh, swept, tmp_path, capsys):
    """A copy of the sweep's table whose toppra row claims a gap 1 % smaller than the sweep
    gives: the sweep is worse than that baseline by 1 %, in that row only."""
    gap = float(next(r for r in read_rows(fresh[0]) if r["key"] == OPT)["gap"])
    against = write(tmp_path / "better.csv", {OPT: {"gap": gap - 0.01}}, src=fresh[0])
    assert main(_gate(against, fresh[1])) == 1
    out = capsys.readouterr()
    assert f"{OPT}: gap" in out.err and "worse than the baseline" in out.err
    assert sum("WORSE" in line for line in out.out.splitlines()) == 1


def test_baseline_exits_1_when_a_solver_loses_a_robustness_case(fresh, swept, tmp_path, capsys):
    """A robustness baseline in which a row the run gets wrong was correct: that case is lost."""
    rows = read_rows(fresh[1])
    right = {r["case"]: r for r in rows if r["correct"] == "True"}
    wrong = next(r for r in rows if r["correct"] != "True" and r["status"] != "unsupported"
                 and r["case"] in right)
    # the baseline's row gave what a correct solver of the same case gave: a row the reader
    # accepts (its verdict is recomputed from these fields, and a bare "correct" is refused)
    took = ("status", "cost", "gap", "feasible", "repair_scale", "outcome", "correct")
    against = write(tmp_path / "robust.csv",
                    {wrong["key"]: {c: right[wrong["case"]][c] for c in took}},
                    src=fresh[1], raw=True)
    assert main(_gate(fresh[0], against)) == 1
    err = capsys.readouterr().err
    assert f"{wrong['key']}: case lost ({wrong['outcome']})" in err


# --- what compare refuses, and what it prints ----------------------------------------------------
def test_refusals_name_the_file_and_what_is_wrong(tmp_path):
    none = tmp_path / "none.csv"
    with pytest.raises(ResultsError) as e:
        compare(none, BASELINE)
    assert str(e.value) == f"{none}: no such results file"
    rows = read_rows(BASELINE)
    cols = [c for c in rows[0] if c != "gap"]
    nogap = tmp_path / "nogap.csv"
    with open(nogap, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(ResultsError) as e:
        compare(BASELINE, nogap)
    assert str(e.value) == f"{nogap}: no column 'gap'; not a results table"
    empty = tmp_path / "empty.csv"
    empty.write_text(BASELINE.read_text().splitlines()[0] + "\n")
    with pytest.raises(ResultsError) as e:
        compare(empty, BASELINE)
    assert str(e.value) == f"{empty}: no result rows; an empty A would let any B pass"
    # an empty B is judged, not refused: every row of A is missing from it
    assert len(compare(BASELINE, empty)[1]) == len(rows)
    damaged = tmp_path / "damaged.csv"
    damaged.write_text(BASELINE.read_text() + "@@ not a row @@\n")
    with pytest.raises(ResultsError, match="damaged.csv: line"):  # strict: never read around it
        compare(BASELINE, damaged)


def test_a_results_directory_is_read_through_its_results_csv(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    write(d / "results.csv", {OPT: {"gap": 0.5}})
    rows, worse = compare(BASELINE, d)
    was = float(row(OPT)["gap"])  # whatever the committed baseline holds
    assert len(rows) == len(read_rows(BASELINE)) and worse == [f"{OPT}: gap {was:+.4%} -> +50.0000%"]


@pytest.mark.parametrize("tol, ok", [(0.0, True), (0.5, True), (-1e-9, False), (float("nan"), False),
                                     (float("inf"), False)])
def test_the_tolerance_is_a_finite_number_at_least_zero(tol, ok):
    from bench.store.compare import check_tolerance

    if ok:
        assert check_tolerance(tol) == tol
        assert compare(BASELINE, BASELINE, tol)[1] == []
    else:
        with pytest.raises(ValueError) as e:
            compare(BASELINE, BASELINE, tol)
        assert str(e.value) == f"--tol-gap must be a finite number >= 0, got {tol}"


@pytest.mark.parametrize("col, value, why", [
    ("cost", 0, "column cost = 0 is not a positive finite number"),
    ("gap", -1, "column gap = -1 is not a finite number > -1 (a cost of zero or below)")])
def test_the_refusal_of_an_impossible_value_says_what_a_value_must_be(tmp_path, col, value, why):
    b = write(tmp_path / "b.csv", {OPT: {col: value}}, raw=True)
    line = 2 + [r["key"] for r in read_rows(BASELINE)].index(OPT)
    with pytest.raises(ResultsError) as e:
        compare(BASELINE, b)
    assert str(e.value) == f"{b}: line {line}: row {OPT}: {why}"


def test_a_nan_gap_is_a_missing_gap(tmp_path):
    assert worse_of(tmp_path, None, {OPT: {"gap": "nan"}}) == [f"{OPT}: gap lost"]


def test_the_table_shows_each_row_its_change_and_its_verdict(tmp_path):
    from bench.store.compare import format_table

    r = row(OPT)
    b = write(tmp_path / "b.csv", {OPT: {"status": "failed", "gap": "", "feasible": False,
                                         "compute_s": 2 * float(r["compute_s"])}})
    rows, _ = compare(BASELINE, b, TOL)
    lines = format_table(rows).splitlines()
    head = lines[0]
    assert head.split() == ["row", "status", "A->B", "gap", "A", "gap", "B", "t", "B/A", "verdict"]
    assert lines[1] == "-" * len(head) and len(lines) == len(rows) + 2
    assert [x.split()[0] for x in lines[2:]] == sorted(x["key"] for x in rows)
    mine = next(x for x in lines if x.startswith(OPT))
    cells = mine.split()
    assert cells[1] == "optimal->failed" and cells[2] == f"{float(r['gap']):+.3%}"
    assert cells[3] == "2.00"  # B took twice as long; B has no gap, so its column is empty
    assert mine.endswith("WORSE: status optimal -> failed; became infeasible; gap lost")
    others = [x for x in lines[2:] if not x.startswith(OPT)]
    assert all(x.endswith("  ok") for x in others)
    unsup = next(x for x in lines if x.startswith(UNSUP))
    assert unsup.split()[1:] == ["unsupported", "ok"]  # no gaps, no times: empty columns
    # the columns line up: each row's status starts where the header's does
    at = head.index("status")
    assert all(x[at - 1] == " " and x[at] != " " for x in lines[2:])


def test_a_real_unsupported_row_is_worse_for_its_status_alone(tmp_path):
    """optimal -> unsupported as a solver writes it (no cost, no gap): one reason, not 'gap lost'."""
    b = {OPT: {"status": "unsupported", "cost": "", "gap": "", "feasible": False}}
    assert worse_of(tmp_path, None, b) == [f"{OPT}: status optimal -> unsupported; became infeasible"]


def test_a_cost_exactly_at_the_tolerance_passes(tmp_path):
    cost = float(row(OPT)["cost"])
    a = {OPT: {"gap": ""}}
    assert worse_of(tmp_path, a, {OPT: {"gap": "", "cost": cost * (1 + TOL)}}) == []


def test_the_table_shows_both_gaps_of_a_changed_row(tmp_path):
    from bench.store.compare import format_table

    b = write(tmp_path / "b.csv", {OPT: {"gap": 0.25}})
    line = next(x for x in format_table(compare(BASELINE, b, TOL)[0]).splitlines()
                if x.startswith(OPT))
    assert line.split()[1:4] == ["optimal", f"{float(row(OPT)['gap']):+.3%}", "+25.000%"]
