"""The command line and the sweep TOML state jerk limits and boundary speeds, and they reach the
problem: the referee checks the answer's end speeds and jerk against them."""

import json

import pytest

from bench.cli import main
from bench.sweep.config import load_config
from bench.sweep.runner import make_problem


def _solve(capsys, *argv):
    code = main(["solve", "--json", *argv])
    return code, (json.loads(capsys.readouterr().out) if code == 0 else None)


def test_boundary_speeds_reach_the_referee(capsys):
    code, row = _solve(capsys, "--fixture", "arch", "--solver", "toppra", "--grid", "100",
                       "--sd-start", "2", "--sd-end", "1")
    assert code == 0 and row["status"] == "optimal" and row["feasible"]
    assert (row["sd_start"], row["sd_end"]) == (2.0, 1.0)
    # moving at both ends is quicker than starting and stopping at rest
    _, rest = _solve(capsys, "--fixture", "arch", "--solver", "toppra", "--grid", "100")
    assert row["cost"] < rest["cost"]


def test_jerk_limits_reach_the_referee(capsys):
    code, row = _solve(capsys, "--fixture", "line", "--solver", "socp3-clarabel", "--grid", "40",
                       "--jmax", "3000")
    assert code == 0 and row["status"] == "optimal" and row["max_jerk_ratio"] <= 1 + 1e-3
    _, second = _solve(capsys, "--fixture", "line", "--solver", "toppra", "--grid", "40",
                       "--jmax", "3000")
    assert second["status"] == "unsupported"


def test_jerk_limits_on_a_path_that_is_not_c3_are_one_line(capsys):
    assert main(["solve", "--fixture", "adept", "--solver", "socp3-clarabel", "--jmax", "3000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "C3 path" in err[0] and err[0].startswith("trajbench: error:")


@pytest.mark.parametrize("option,value", [("--sd-start", "-1"), ("--sd-end", "nan")])
def test_a_bad_boundary_speed_is_refused_naming_the_option(capsys, option, value):
    with pytest.raises(SystemExit) as e:
        main(["solve", "--fixture", "arch", "--solver", "toppra", option, value])
    assert e.value.code == 2 and option in capsys.readouterr().err.strip().splitlines()[-1]


def test_a_sweep_toml_states_boundary_speeds_and_jerk(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('fixtures = ["line"]\n[limits]\nsd_start = 0.5\njmax = 3000\n'
                 '[solvers.socp3-clarabel]\ngrids = [40]\n')
    cfg = load_config(f)
    p = make_problem("line", 1.0, cfg.limits)
    assert p.sd_start == 0.5 and (p.j_hi == 3000).all()


def test_smooth_rescues_a_path_written_too_coarsely(tmp_path, capsys):
    """The arch at 1000 rows written to 1 um is refused; with --smooth 1e-6 its time-optimal
    answer is the exact curve's (unsmoothed, such a file gave 35-1000x the exact time)."""
    import numpy as np

    from paths import get_fixture

    pts = get_fixture("arch")(np.linspace(0, 1, 1000))
    f = tmp_path / "um.csv"
    f.write_text("x,y,z\n" + "".join(",".join(f"{v:.6f}" for v in p) + "\n" for p in pts))
    assert main(["solve", "--path-csv", str(f), "--solver", "toppra", "--grid", "200"]) == 2
    assert "too coarse" in capsys.readouterr().err
    code, row = _solve(capsys, "--path-csv", str(f), "--solver", "toppra", "--grid", "200",
                       "--smooth", "1e-6")
    _, exact = _solve(capsys, "--fixture", "arch", "--solver", "toppra", "--grid", "200")
    assert code == 0 and row["status"] == "optimal"
    assert row["cost"] == pytest.approx(exact["cost"], rel=0.01)
    assert main(["solve", "--fixture", "arch", "--solver", "toppra", "--smooth", "1e-6"]) == 2
