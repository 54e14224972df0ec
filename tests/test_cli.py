"""The command line: JSON fields, error messages and exit codes."""

import json

import pytest

from bench.cli import main

FIELDS = {"solver", "fixture", "grid", "nv", "kappa", "status", "claimed_cost", "cost",
          "travel_time", "feasible", "max_torque_ratio", "max_velocity_ratio", "repair_scale",
          "compute_s"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_json_has_every_field(capsys):
    code, out, _ = run(capsys, "solve", "--fixture", "arch", "--solver", "singh-modified",
                       "--json", "--repeat", "2")
    assert code == 0
    row = json.loads(out)
    assert FIELDS <= set(row)
    assert row["status"] == "optimal" and row["feasible"] and row["grid"] == 80
    assert row["ref_joint"] in (1, 2, 3) and len(row["abs_diff_sums_deg"]) == 3
    assert row["compute_s"] > 0


def test_list_shows_every_solver(capsys):
    from solvers import REGISTRY

    code, out, _ = run(capsys, "list")
    assert code == 0 and all(name in out for name in REGISTRY)


@pytest.mark.parametrize("argv, needle", [
    (["--fixture", "zigzag", "--solver", "shin"], "valid: line, arch, spring, adept"),
    (["--fixture", "arch", "--solver", "simplex"], "valid: singh"),
    (["--fixture", "arch", "--solver", "shin", "--ref-joint", "2"], "--ref-joint applies"),
    (["--fixture", "arch", "--solver", "singh", "--ref-joint", "7"], "--ref-joint must be 1..3"),
    (["--fixture", "arch", "--solver", "idp", "--param", "bogus=1"],
     "--param bogus=1: not KEY=VALUE with a parameter of idp (passes, shrink, grid_schedule, tol, "
     "refine, refine_tol, guide)"),
    (["--fixture", "arch", "--solver", "idp", "--param", "tol"], "--param tol: not KEY=VALUE"),
    (["--fixture", "arch", "--solver", "idp", "--param", "shrink=2"], "shrink must be a number in (0, 1]"),
    (["--fixture", "arch", "--solver", "copp-ra", "--param", "tol=1"], "it has none besides"),
])
def test_bad_input_exit_2(capsys, argv, needle):
    code, _, err = run(capsys, "solve", *argv)
    assert code == 2 and needle in err and "Traceback" not in err


@pytest.mark.parametrize("argv", [["--grid", "0"], ["--grid", "-5"], ["--kappa", "1.5"],
                                  ["--vmax", "0"], ["--tau-max", "-1"]])
def test_bad_numbers_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(["solve", "--fixture", "arch", "--solver", "shin", *argv])
    assert e.value.code == 2


def test_unreachable_csv_point_exit_2(capsys, tmp_path):
    f = tmp_path / "far.csv"
    f.write_text("x,y,z\n0,0,-0.4\n0.3,0.3,-0.4\n0.31,0.3,-0.4\n0.32,0.3,-0.4\n")
    code, _, err = run(capsys, "solve", "--path-csv", str(f), "--solver", "shin")
    assert code == 2 and "line 3" in err and "unreachable" in err


def test_a_solver_parameter_from_the_command_line_reaches_the_solver(capsys):
    """idp at tol 1e-2 stops after fewer passes than at 1e-6, and says so in its row."""
    rows = []
    for tol in ("1e-2", "1e-6"):
        code, out, _ = run(capsys, "solve", "--fixture", "arch", "--solver", "idp", "--grid", "200",
                           "--param", f"tol={tol}", "--param", "grid_schedule=4,2,1", "--json")
        assert code == 0
        rows.append(json.loads(out))
    assert rows[0]["status"] == rows[1]["status"] == "optimal"
    assert rows[0]["cost"] > rows[1]["cost"]
