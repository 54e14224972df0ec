import warnings

import numpy as np
import pytest
from backends import MISSING

from bench.judge.row import solve_and_judge
from paths import get_fixture
from robots import Delta
from solvers.problem import Problem


@pytest.fixture(scope="session")
def robot():
    return Delta()


@pytest.fixture(scope="session")
def problems(robot):
    """Time-optimal problems on every fixture, built once."""
    return {name: Problem.make(robot, get_fixture(name)) for name in ("line", "arch", "spring",
                                                                       "adept")}


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def reference():
    """The N = 2000 SOCP's verified cost per (fixture, kappa), computed once per test session."""
    cache = {}

    def get(robot, fixture, kappa=1.0):
        key = (fixture, kappa)
        if key not in cache:
            pr = Problem.make(robot, get_fixture(fixture), kappa=kappa)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # cvxpy's 'may be inaccurate' (message kept in row)
                row, _ = solve_and_judge(pr, "socp-cvxpy", fixture, grid=2000)
            assert row["status"] == "optimal" and row["feasible"], row
            cache[key] = row["cost"]
        return cache[key]

    return get


# The slow tier (`make test-all`, CI; `make test` leaves it out): the tests whose wall time, in
# `pytest -n 2 --durations` of the whole suite on the 2-core machine (2026-12-23), put the quick tier
# past its budget of minutes.  They were moved by their time alone: none has been made cheaper yet
# (docs/testing.md's rule asks that first, and a smaller problem may serve several).  Each kind of
# test keeps quick members: the deadline set at N = 200, the gate (test_runner.py's baseline and
# the robustness baseline), the CLI's and the store's refusals, the report's content checks.
# An entry is a node id or its prefix; a test may also carry @pytest.mark.slow itself.
SLOW = {
    "tests/test_deadlines.py::test_every_socp_meets_every_deadline[": "N800",  # the N = 800 half
    "tests/test_dask_deploy.py::": "",  # real schedulers and workers: 20-56 s each
    "tests/test_executor_faults.py::": "",  # workers killed on purpose: 10-40 s each
    "tests/test_compare.py::test_baseline_": "",  # the baseline sweep again, 26-53 s each
    "tests/test_hostile_cli.py::test_a_silent_listener_and_an_http_answer": "",  # 41 s of timeouts
    "tests/test_bad_input.py::test_the_memory_estimate_bounds_the_measured_peak": "",  # 39 s
    "tests/test_report_browser.py::": "",  # Chromium: 36 s
    "tests/test_bounds_checked.py::": "",  # numba's bounds-checked rebuild: 35 s
    "tests/test_runner.py::test_interrupted_sweep_resumes_without_losing_rows": "",  # 31 s
    "tests/test_runner.py::test_dask_executor_gives_the_same_rows_as_the_local_one": "",  # 19 s
    "tests/test_idp.py::test_idp_meets_the_fine_grid_optimum_without_repair": "",  # 25 s
    "tests/test_layout.py::test_a_hidden_backend_disables_only_its_own_solver": "",  # 22 s
    "tests/test_integrity.py::test_two_concurrent_runs_write_each_row_once": "",  # 19 s
    "tests/test_integrity.py::test_kill_9_of_the_runner_takes_its_children_down": "",  # 12 s
    "tests/test_integrity.py::test_ctrl_c_stops_with_one_line_exit_130_and_a_valid_table": "",
    "tests/test_report_plots.py::test_no_legend_covers_a_point_or_a_label": "",  # 19 s
    "tests/test_phase_integration.py::test_totg_and_bobrow_agree_on_the_tangent_path": "",  # 15 s
    "tests/test_suite.py::test_copps_published_travel_time_is_reproduced": "",  # 11 s
    "tests/test_criterion.py::test_local_and_dask_executors_give_the_same_rows": "",  # 9 s
}


# a test parametrised by the name of a solver whose optional backend this machine lacks skips,
# saying why, instead of failing on `unsupported`


def pytest_collection_modifyitems(config, items):
    for item in items:
        params = getattr(getattr(item, "callspec", None), "params", {})
        missing = [v for v in params.values() if isinstance(v, str) and v in MISSING]
        if missing:
            item.add_marker(pytest.mark.skip(reason=f"{missing[0]}: {MISSING[missing[0]]}"))
        for prefix, within in SLOW.items():
            if item.nodeid.startswith(prefix) and within in item.nodeid:
                item.add_marker(pytest.mark.slow)
                break
