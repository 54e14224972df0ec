"""One reader for results.csv and results.parquet: every tamper case of a CSV is applied to a
parquet too, and both go through the same row check -- physical values, the key against its
fields, repeated keys, and the derived columns (the gap; a robustness row's expected outcome,
outcome and correct) recomputed from the row's own fields.

A contradiction (a derived column or a value no run writes) is refused by every reader, naming the
file, the row and the column: `compare` and `baseline` (strict), `report` and `--resume` (which
otherwise read around a damaged line).  Damage (a bad status, a repeated key) is refused by the
strict readers and by the parquet, and left out with a warning by the CSV's lenient ones."""

import csv
from pathlib import Path

import pytest

from bench.cli import main
from bench.store.compare import compare
from bench.store.schema import COLUMNS, RESULTS, read_results, read_rows, write_parquet
from bench.store.table import ResultsError, read_table, repair_table

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "results" / "baseline.csv"
ROBUST = ROOT / "results" / "robustness_baseline.csv"
OPT = "toppra|arch|1|100|"
TINY = "toppra|robust:tiny-path|1|100|"  # +1718 % over the closed form: wrong outcome
SHIN_CUSP = "shin|robust:cusp|1|100|80"  # infeasible on a solvable case: wrong outcome
CUSP = "socp-clarabel|robust:cusp|1|100|"  # correct, a closed form
TURN = "toppra|robust:turning-point|1|100|"  # correct, a fine-grid reference


def _gap(r: dict) -> str:
    return repr((float(r["cost"]) - float(r["reference_cost"])) / float(r["reference_cost"]))


def _below_closed_form(r: dict) -> None:
    """The cost set 62 % below its proven closed form, its gap along: only the verdict says
    'correct'."""
    r["cost"] = repr(0.38 * float(r["reference_cost"]))
    r["gap"] = _gap(r)


def _closed_form_moved(r: dict) -> None:
    """The closed form itself edited, and every column that follows from it made to agree."""
    r["reference_cost"] = repr(float(r["cost"]))
    r["gap"] = _gap(r)
    r["expected"] = f"closed form {float(r['cost']):.6g} +0.05"


def _dup(rows: list[dict], key: str) -> list[dict]:
    return rows + [dict(next(r for r in rows if r["key"] == key))]


def _edit(key: str, fn):
    def apply(rows):
        for r in rows:
            if r["key"] == key:
                fn(r)
        return rows
    return apply


def _set(which: str, **cols):
    return _edit(which, lambda r: r.update(cols))


# (name, source table, edit, what the refusal says, a contradiction (refused by every reader)?)
CASES = [
    ("cost negative", BASELINE, _set(OPT, cost="-0.1"), "column cost = -0.1 is not a positive", True),
    ("cost infinite", BASELINE, _set(OPT, cost="inf"), "column cost = inf is not a positive", True),
    ("reference zero", BASELINE, _set(OPT, reference_cost="0.0"),
     "column reference_cost = 0.0 is not a positive", True),
    ("gap -3", BASELINE, _set(OPT, gap="-3.0"), "column gap = -3.0 is not a finite number > -1", True),
    ("gap disagrees", BASELINE, _edit(OPT, lambda r: r.update(gap=repr(float(r["gap"]) - 0.01))),
     "column gap = ", True),
    ("gap blanked", BASELINE, _set(OPT, gap=""), "column gap = empty disagrees", True),
    ("key mismatch", BASELINE, _set(OPT, key="toppra|arch|1|999|"),
     "column key does not match its fields, which give 'toppra|arch|1|100|'", True),
    ("status unknown", BASELINE, _set(OPT, status="great"), "status 'great' is not one of", False),
    ("key repeated", BASELINE, lambda rows: _dup(rows, OPT), "repeats the row of", False),
    ("tiny-path marked correct", ROBUST, _set(TINY, outcome="correct", correct="True"),
     "column outcome = 'correct' disagrees with the row's status, cost and case, which give "
     "'wrong outcome'", True),
    ("infeasible marked correct", ROBUST, _set(SHIN_CUSP, outcome="correct", correct="True"),
     "column outcome = 'correct' disagrees", True),
    ("correct alone flipped", ROBUST, _set(CUSP, correct="False"),
     "column correct = 'False' disagrees", True),
    ("cost below the closed form", ROBUST, _edit(CUSP, _below_closed_form),
     "column outcome = 'correct' disagrees with the row's status, cost and case, which give "
     "'wrong outcome'", True),
    ("closed form moved", ROBUST, _edit(CUSP, _closed_form_moved),
     "column reference_cost = ", True),
    ("expected edited", ROBUST, _set(TURN, expected="reference 9 +0.05"),
     "column expected = 'reference 9 +0.05' disagrees", True),
    ("case unknown", ROBUST, _set(TURN, case="no-such-case"), "column case = 'no-such-case'", True),
    ("verdict on a row of no case", BASELINE, _set(OPT, outcome="correct"),
     "column outcome = 'correct' on a row of no case", True),
]
IDS = [c[0] for c in CASES]


def _tampered(tmp_path: Path, src: Path, edit, fmt: str) -> Path:
    rows = edit([dict(r) for r in read_rows(src)])
    d = tmp_path / fmt
    d.mkdir()
    if fmt == "parquet":
        return write_parquet(rows, d / "results.parquet")
    with open(d / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    return d / "results.csv"


def _key_of(src: Path, name: str) -> str:
    return {BASELINE: OPT, ROBUST: {"tiny-path marked correct": TINY,
                                    "infeasible marked correct": SHIN_CUSP,
                                    "expected edited": TURN, "case unknown": TURN}.get(name, CUSP)
            }[src]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
@pytest.mark.parametrize("name, src, edit, says, contradiction", CASES, ids=IDS)
def test_each_tamper_case_is_refused_by_compare_in_either_format(tmp_path, fmt, name, src, edit,
                                                                 says, contradiction):
    f = _tampered(tmp_path, src, edit, fmt)
    with pytest.raises(ResultsError) as e:
        compare(f, src)
    msg = str(e.value)
    assert msg.startswith(f"{f}: ") and says in msg, msg
    if contradiction and name != "key mismatch":  # the row is named by its key
        assert f"row {_key_of(src, name)}: " in msg, msg
    with pytest.raises(ResultsError):  # on either side
        compare(src, f)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
@pytest.mark.parametrize("name, src, edit, says, contradiction", CASES, ids=IDS)
def test_report_and_resume_refuse_a_contradiction_and_read_around_damage(tmp_path, capsys, fmt,
                                                                         name, src, edit, says,
                                                                         contradiction):
    """report reads through read_results, --resume through repair_table: a contradiction is
    refused by both (the file left as it was, the edit kept as evidence); damage in a CSV is left
    out with a warning (and on resume dropped, to be recomputed), in a parquet refused."""
    f = _tampered(tmp_path, src, edit, fmt)
    before = f.read_bytes()
    if contradiction or fmt == "parquet":
        with pytest.raises(ResultsError) as e:
            read_results(f.parent)
        assert says in str(e.value)
        if fmt == "csv":
            with pytest.raises(ResultsError) as e:
                repair_table(f, RESULTS)
            assert says in str(e.value) and f.read_bytes() == before
        return
    rows = read_results(f.parent)
    assert says in capsys.readouterr().err
    assert {r["key"] for r in rows} <= {r["key"] for r in read_rows(src)}
    repair_table(f, RESULTS)
    assert read_table(f, RESULTS, strict=True) == rows  # rewritten without the damaged row


@pytest.mark.parametrize("command", ["report", "compare"])
def test_the_commands_refuse_a_tampered_verdict_in_one_line_naming_row_and_column(tmp_path, capsys,
                                                                                  command):
    f = _tampered(tmp_path, ROBUST, _set(TINY, outcome="correct", correct="True"), "csv")
    argv = ["report", str(f.parent), "--out", str(tmp_path / "rep")] if command == "report" \
        else ["compare", str(ROBUST), str(f)]
    assert main(argv) == 2
    out = capsys.readouterr()
    err = out.err.strip().splitlines()
    assert len(err) == 1 and TINY in err[0] and "column outcome" in err[0], err
    assert out.out == ""  # refused before any table is printed
    assert not (tmp_path / "rep" / "report.md").exists()


def test_a_table_without_a_derived_column_gets_it_recomputed(tmp_path):
    """An older layout without `gap` or `outcome`: read by its columns, the derived ones filled
    in from the row's fields -- the same values a run writes."""
    for src, drop in ((BASELINE, "gap"), (ROBUST, "outcome"), (ROBUST, "correct")):
        rows = read_rows(src)
        f = tmp_path / f"no-{drop}.csv"
        with open(f, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=[c for c in COLUMNS if c != drop],
                               extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        assert read_rows(f) == rows, drop


def test_the_committed_baselines_agree_with_their_own_fields():
    """Every row run and committed passes the recomputation: the check refuses edits, not the
    writer's own rows."""
    for src in (BASELINE, ROBUST):
        assert read_table(src, RESULTS, strict=True) == read_rows(src)
        assert len(read_rows(src)) > 30
