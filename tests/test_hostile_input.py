"""Silent wrong answers and tracebacks at the solver and input layer: one test per class.

Each test fails on the code before the fix (the commit that adds it says what it used to do)."""

import re
from pathlib import Path

import numpy as np
import pytest

from solvers.problem import STATUSES

# --- 1. every backend status goes through its backend's table --------------------------------


def _backend_statuses():
    """(backend, table, raw status) for every status each backend package itself defines."""
    import casadi
    import clarabel
    import copp_py
    import cvxpy.settings as cs
    from toppra.algorithm.algorithm import ParameterizationReturnCode

    from solvers.copp_backend import COPP_ERRORS, COPP_STATUS
    from solvers.phase_plane.toppra import TOPPRA_STATUS
    from solvers.socp.casadi import IPOPT_STATUS
    from solvers.socp.common import CLARABEL_STATUS
    from solvers.socp.cvxpy import CVXPY_STATUS

    out = [("clarabel", CLARABEL_STATUS, m) for m in dir(clarabel.SolverStatus)
           if not m.startswith("_")]
    out += [("copp", COPP_STATUS, m) for m in dir(copp_py.clarabel.ClarabelSolverStatus)
            if not m.startswith("_")]
    out += [("copp-errors", COPP_ERRORS, n) for n in dir(copp_py)
            if isinstance(getattr(copp_py, n), type) and issubclass(getattr(copp_py, n),
                                                                    copp_py.CoppError)]
    out += [("cvxpy", CVXPY_STATUS, s) for s in
            {*cs.SOLUTION_PRESENT, *cs.INF_OR_UNB, *cs.INACCURATE, *cs.ERROR}]
    out += [("toppra", TOPPRA_STATUS, m.name) for m in ParameterizationReturnCode]
    # casadi's IPOPT plugin holds IPOPT's ApplicationReturnStatus names as strings
    lib = next(Path(casadi.__file__).parent.glob("libcasadi_nlpsol_ipopt.so*")).read_bytes()
    names = set(re.findall(rb"\b((?:[A-Z][a-zA-Z]+_)+[A-Za-z]+)\x00", lib))
    ipopt = {n.decode() for n in names if n.decode().split("_")[0] in (
        "Solve", "Solved", "Feasible", "Infeasible", "Search", "Diverging", "User", "Maximum",
        "Restoration", "Error", "Not", "Invalid", "Unrecoverable", "NonIpopt", "Insufficient",
        "Internal")}
    assert {"Solve_Succeeded", "Solved_To_Acceptable_Level"} <= ipopt, "IPOPT names not found"
    out += [("ipopt", IPOPT_STATUS, n) for n in ipopt]
    return out


def test_every_backend_status_is_in_its_table_and_no_inaccurate_one_is_optimal():
    from solvers.status_map import known, map_status

    rows = _backend_statuses()
    assert len({b for b, _, _ in rows}) == 6
    missing = [(b, raw) for b, table, raw in rows if not known(table, raw)]
    assert not missing, f"statuses without a row in their backend's table: {missing}"
    for b, table, raw in rows:
        st = map_status(table, raw)
        assert st in STATUSES, (b, raw, st)
        lowered = raw.lower()
        if "almost" in lowered or "inaccurate" in lowered or "acceptable" in lowered:
            assert st != "optimal" and (st == "inaccurate" or "infeas" in lowered
                                        or "unbounded" in lowered or "dual" in lowered), (b, raw)
        if st == "optimal":  # exactly one way to be optimal per backend
            assert lowered.replace("_", "") in ("solved", "optimal", "solvesucceeded", "ok"), (b, raw)
    # a status no table knows is failed, never optimal
    assert map_status({"Solved": "optimal"}, "SolvedButDifferently") == "failed"


def test_copp_socp_almost_solved_is_inaccurate_end_to_end(robot, monkeypatch):
    """An answer copp's Clarabel ends AlmostSolved is `inaccurate` through the adapter and the row,
    never `optimal` (it once was).  Which problem ends AlmostSolved depends on the machine's
    rounding (kappa 0.5, N 400 on `line` did on one CPU and not on another), so copp's real answer
    is taken and only its status set to ALMOST_SOLVED, as copp-py 0.2.3 spells it."""
    from bench.judge.row import solve_and_judge
    from paths import get_fixture
    from solvers.copp_backend import copp
    from solvers.problem import Problem

    module = copp.solver.copp2_socp
    real = module.solve_expert

    class Almost:
        def __init__(self, res):
            self.a, self.solver_status = res.a, "ClarabelSolverStatus.ALMOST_SOLVED"

    monkeypatch.setattr(module, "solve_expert", lambda *a, **k: Almost(real(*a, **k)))
    pr = Problem.make(robot, get_fixture("line"), kappa=0.5)
    row, sol = solve_and_judge(pr, "copp-socp", "line", warmup=False, grid=100)
    assert "ALMOST_SOLVED" in sol.message and sol.has_profile
    assert sol.status == "inaccurate" and row["status"] == "inaccurate"


# --- 2. rows whose digits are too coarse for their spacing; near repeats ----------------------


def _arch_rows(n, fmt):
    from paths import get_fixture

    pts = get_fixture("arch")(np.linspace(0, 1, n))
    return "x,y,z\n" + "".join(",".join(fmt % v for v in p) + "\n" for p in pts), pts


@pytest.mark.parametrize("n", [1000, 10000])
def test_dense_rows_rounded_to_a_micrometre_are_refused_and_can_be_smoothed(tmp_path, n):
    """The arch sampled at 1000 / 10000 rows and written to 1 um: the spline's curvature energy
    comes from the rounding (measured 10x-5e4x the exact curve's), so the file is refused; the
    same rows at 12 digits are accepted; smoothed within 1 um they give the exact curvature."""
    from paths import PathError, load_path
    from paths.resolution import curvature_energy

    coarse, exact = tmp_path / "um.csv", tmp_path / "fine.csv"
    coarse.write_text(_arch_rows(n, "%.6f")[0])
    text, pts = _arch_rows(n, "%.12f")
    exact.write_text(text)
    with pytest.raises(PathError, match=r"um\.csv: rows written to 1e-06 m are too coarse"):
        load_path(csv=str(coarse))
    fine = load_path(csv=str(exact))
    e_exact = curvature_energy(fine.knots, fine.points)
    smooth = load_path(csv=str(coarse), smooth=1e-6)
    assert np.sqrt(np.mean(np.sum((smooth.points - pts) ** 2, 1))) < 2e-6
    assert curvature_energy(smooth.knots, smooth.points) == pytest.approx(e_exact, rel=0.02)


def test_a_row_repeated_with_a_tiny_offset_is_refused_with_its_line(tmp_path):
    from paths import PathError, load_path

    text, pts = _arch_rows(40, "%.12f")
    lines = text.splitlines()
    lines.insert(11, ",".join("%.12f" % (v + 1e-11) for v in pts[9]))  # after row 10 (line 11)
    f = tmp_path / "rep.csv"
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(PathError, match=r"rep\.csv: line 12: point is 1\.\d+e-11 m from the "
                                        r"previous row \(line 11\), a near repeat"):
        load_path(csv=str(f))


# --- 4. extra fields in a row; a joint-space file of the wrong width ---------------------------


def test_extra_fields_and_a_wrong_joint_count_name_the_file_and_line(tmp_path):
    from paths import PathError, load_path
    from robots import get_robot

    f = tmp_path / "extra.csv"
    f.write_text("x,y,z\n0,0,-0.40\n0.02,0.01,-0.41,7\n0.04,0.01,-0.42\n0.06,0,-0.42\n")
    with pytest.raises(PathError, match=r"extra\.csv: line 3: 4 fields for the 3 columns"):
        load_path(csv=str(f))
    g = tmp_path / "three.csv"
    g.write_text("q1,q2,q3\n0,0,0.1\n0.1,0.1,0.2\n0.2,0.1,0.3\n0.3,0.2,0.4\n")
    with pytest.raises(PathError, match=r"three\.csv: 3 joint column\(s\) .* ur5 has 6 joints"):
        load_path(csv=str(g), robot=get_robot("ur5"))


# --- 3. a near-singular row between the uniform samples ----------------------------------------


def test_a_near_singular_row_between_the_samples_is_refused(tmp_path, robot):
    """A dip to |det D| = 0.0055 (floor 0.15) whose rows all lie between two of the 1001 uniform
    samples (the s column compresses it into 5e-4 around s = 0.5005): it was accepted."""
    from paths import PathError, check_singularities, load_path, write_path_csv

    u = np.linspace(0, 1, 2001)
    pts = np.stack([-0.06 + 0.12 * u, 0 * u, -0.45 - 0.095 * np.exp(-((u - 0.5) / 0.02) ** 2)], 1)
    uu = np.linspace(0, 1, 200001)
    g = 1 - (1 - 5e-3) * np.exp(-((uu - 0.5) / 0.06) ** 2)  # ds/du: small around the dip
    G = np.concatenate([[0], np.cumsum((g[1:] + g[:-1]) / 2 * np.diff(uu))])
    s = np.interp(u, uu, G / G[-1])
    s = s + 0.002 * s * (1 - s)  # the dip to s = 0.5005, between the samples 0.500 and 0.501
    f = tmp_path / "dip.csv"
    write_path_csv(f, pts, s)
    low = robot.singularity_measures(pts[1000:1001])[0][0]
    assert low < 0.1 * robot.MIN_DET_D
    path = load_path(csv=str(f), robot=robot, allow_near_singular=True)
    grid = path(np.linspace(0, 1, 1001))
    assert robot.singularity_measures(grid)[0].min() > robot.MIN_DET_D  # the samples miss it
    with pytest.raises(PathError, match=r"dip\.csv: line \d+: point .* near a singularity"):
        load_path(csv=str(f), robot=robot)
    path.source_lines = None  # the spline between the rows is checked too, not the rows alone
    with pytest.raises(PathError, match=r"dip\.csv: point at s = 0\.500\d+, .* near a singularity"):
        check_singularities(path, robot)


# --- 5. memory under the process's own limit; compute budget for the dynamic programs --------

ROOT = Path(__file__).resolve().parent.parent


def test_a_process_memory_limit_is_respected_before_allocating():
    """copp-ra at grid 500000 under ulimit -v 2.5 GB: the guard counted physical RAM only and
    the solve died of a MemoryError traceback."""
    import resource
    import subprocess
    import sys

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (int(2.5 * 2**30), int(2.5 * 2**30)))

    res = subprocess.run([sys.executable, "-m", "bench", "solve", "--fixture", "arch", "--solver",
                          "copp-ra", "--grid", "500000"], cwd=ROOT, capture_output=True, text=True,
                         preexec_fn=limit, timeout=600)
    err = res.stderr.strip()
    assert res.returncode == 2, err[-2000:]
    assert len(err.splitlines()) == 1 and "ulimit -v" in err and "GB (estimate)" in err, err


@pytest.mark.parametrize("solver, grid, nv", [("idp", None, 100000), ("shin", 100, 20000),
                                              ("singh-modified", 200, 5000)])
def test_a_dynamic_program_past_the_work_budget_is_refused(solver, grid, nv):
    from bench.judge.row import WORK_BUDGET, MemoryLimitError, check_memory
    from solvers import REGISTRY

    assert REGISTRY[solver].work_estimate(grid or 400, nv) > WORK_BUDGET
    with pytest.raises(MemoryLimitError, match=rf"{solver} at grid \d+ x nv {nv} takes about "
                                               r"\S+ transitions \(estimate\), over the budget"):
        check_memory(solver, grid, nv)
    check_memory(solver, grid, 40)  # the same grid at a sane nv is fine


# --- 7. limits far outside the robot's scale ---------------------------------------------------


@pytest.mark.parametrize("kw, needle", [
    ({"vmax": 1e-300}, "velocity limit of joint 1: upper 1e-300"),
    ({"vmax": 2.0, "vmin": -1e9}, "velocity limit of joint 1: lower -1e+09"),
    ({"tau_max": [1.0, 1e300, 1.0]}, "torque limit of joint 2: upper 1e+300"),
    ({"amax": 1e-12}, "acceleration limit of joint 1: upper 1e-12"),
])
def test_a_limit_outside_the_documented_range_is_refused(robot, kw, needle):
    """vmax = 1e-300 gave toppra and shin `optimal` with an infinite time (shin's levels NaN)."""
    from paths import get_fixture
    from solvers.problem import LIMIT_RANGE, Problem

    with pytest.raises(ValueError, match=re.escape(needle) + ".* outside the meaningful range"):
        Problem.make(robot, get_fixture("arch"), **kw)
    # the ends of the range are accepted: the range is what the docs say
    lo, hi = LIMIT_RANGE
    for v in (lo * 1.001 * robot.default_vmax, hi * 0.999 * robot.default_vmax):
        Problem.make(robot, get_fixture("arch"), vmax=v)


# --- 6. a deadline below any feasible time ----------------------------------------------------


@pytest.mark.parametrize("solver", ["socp-clarabel", "socp-cvxpy", "socp-casadi"])
@pytest.mark.parametrize("kappa, tf", [(1.0, 0.05), (1.0, 1e-300), (0.5, 1e-300)])
def test_a_deadline_below_the_minimum_time_is_infeasible_with_the_reason(robot, solver, kappa, tf):
    """kappa = 1, tf = 0.05 s ended `failed` (InsufficientProgress); tf = 1e-300 `failed` for
    cvxpy and casadi.  The minimum time on arch is ~0.095 s (N = 100): both are below it."""
    from bench.judge.row import solve_and_judge
    from paths import get_fixture
    from solvers.problem import Problem

    pr = Problem.make(robot, get_fixture("arch"), kappa=kappa, tf=tf)
    row, sol = solve_and_judge(pr, solver, "arch", warmup=False, grid=100)
    assert sol.status == "infeasible", (sol.status, sol.message)
    t_min = float(re.search(r"the minimum time is (\S+) s", sol.message).group(1))
    free, _ = solve_and_judge(Problem.make(robot, get_fixture("arch")), solver, "arch",
                              warmup=False, grid=100)
    assert t_min == pytest.approx(free["travel_time"], rel=1e-3) and t_min > tf


# --- 8. a peer's weakness at extreme limit scales shows in the gap ------------------------------


def test_copp_ra_at_a_tiny_velocity_limit_shows_in_the_judged_gap(robot):
    """arch at vmax = 1e-4 rad/s: copp-ra answers `optimal` and feasible at ~24,015 s where the
    reference (socp-clarabel, confirmed by toppra) is ~17,081 s.  That is copp-ra's own answer, not
    patched: the row's gap, computed as a sweep computes it, must say so.  At 1e-3 it agrees."""
    import types

    from bench.judge.optimum import get_reference
    from bench.judge.row import solve_and_judge
    from bench.sweep.runner import _finish
    from paths import get_fixture
    from solvers.problem import Problem

    task = {"solver": "copp-ra", "fixture": "arch", "kappa": 1.0, "grid": 400, "nv": None,
            "tol": None}
    gaps = {}
    for vmax in (1e-4, 1e-3):
        pr = Problem.make(robot, get_fixture("arch"), vmax=vmax)
        ref = get_reference(pr, "arch", 400, 400, cache_dir=None)
        assert not ref["flagged"], ref["flags"]  # the reference's two methods agree
        row, _ = solve_and_judge(pr, "copp-ra", "arch", warmup=False, grid=400)
        gaps[vmax] = _finish(row, task, {("arch", 1.0): ref}, types.SimpleNamespace(jobs=1))
    slow = gaps[1e-4]
    assert slow["status"] == "optimal" and slow["feasible"]  # copp-ra's claim, left as it is
    assert slow["gap"] > 0.01, slow["gap"]  # measured +40.6 %
    assert abs(gaps[1e-3]["gap"]) < 1e-3, gaps[1e-3]["gap"]
