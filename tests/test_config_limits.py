"""A sweep TOML states every limit the command line can ([limits]), and those limits reach the
problems its rows solve and the reference they are measured against."""

import pytest

from bench.judge.optimum import reference_key
from bench.sweep.config import ConfigError, load_config
from bench.sweep.runner import make_problem, row_task

BASE = """
fixtures = ["arch", "ur5-reach"]
kappas = [1.0]
repeat = 1
[solvers.toppra]
grids = [60]
"""


def _cfg(tmp_path, limits: str):
    f = tmp_path / "c.toml"
    f.write_text(BASE + limits)
    return load_config(f)


def test_limits_reach_every_row_and_the_reference(tmp_path):
    cfg = _cfg(tmp_path, "[limits]\nvmax = 1.5\namax = 30\n")
    tasks = cfg.tasks()
    assert all(t["limits"] == {"vmax": 1.5, "amax": 30} for t in tasks)
    for fx in ("arch", "ur5-reach"):
        p = make_problem(fx, 1.0, cfg.limits)
        assert (p.v_hi == 1.5).all() and (p.a_hi == 30).all() and (p.a_lo == -30).all()
        # the reference is keyed by the limits: a changed limit is another reference
        assert reference_key(p, 200, 400) != reference_key(make_problem(fx, 1.0), 200, 400)
    row = row_task(tasks[0], 1)[0]
    default = row_task({**tasks[0], "limits": {}}, 1)[0]
    # a tighter velocity limit can only slow the motion down, and it binds here (toppra imposes it
    # at the nodes only, so between them the referee finds it up to about 1 % over)
    assert row["status"] == default["status"] == "optimal"
    assert row["max_velocity_ratio"] == pytest.approx(1.0, abs=1e-2) and row["cost"] > default["cost"]


@pytest.mark.parametrize("limits,needle", [
    ("[limits]\nvmax = -1\n", "velocity limits must be finite"),
    ("[limits]\nvmax = [1, 2]\n", "limits.vmax: 2 values for arch's 3 joints"),
    ("[limits]\njerk = 3\n", "unknown key 'limits.jerk'"),
    ("[limits]\ntau_max = 'a'\n", "limits.tau_max must be a finite number"),
])
def test_bad_limits_are_refused_naming_the_key(tmp_path, limits, needle):
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.").replace("'", "'")):
        _cfg(tmp_path, limits)
