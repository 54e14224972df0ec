"""The commands about one problem: `list` (robots, fixtures, solvers) and `solve`."""

from __future__ import annotations

import json
import sys

import numpy as np

from bench.cli.args import kappa, limit_values, param_value, path_speed, positive_float, positive_int
from bench.judge.row import solve_and_judge
from bench.store.table import warn
from paths import ALL_FIXTURES, fixture_robot, load_path
from paths.csv_path import INTERPS
from robots import ROBOTS, get_robot
from solvers import REGISTRY, get_solver
from solvers.problem import LIMIT_KEYWORDS, Problem, lone_lower


def add_commands(sub) -> None:
    sub.add_parser("list", help="robots, fixtures and solvers")
    s = sub.add_parser("solve", help="solve one problem and print the referee's verdict")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("--fixture", help="a named path (trajbench list shows them)")
    src.add_argument("--path-csv", help="a user path: CSV of x,y,z (m, the DELTA) or q1,...,qn "
                                        "(rad), e.g. examples/delta_pick.csv")
    s.add_argument("--solver", required=True, help="a solver name (trajbench list shows them)")
    s.add_argument("--robot", choices=list(ROBOTS),
                   help="default: the fixture's robot, else delta; kinematic sizes itself by the CSV")
    s.add_argument("--grid", type=positive_int, default=None, help="path segments")
    s.add_argument("--nv", type=positive_int, default=None, help="DP velocity levels")
    s.add_argument("--kappa", type=kappa, default=1.0,
                   help="cost weight in [0, 1]: 1 time-optimal (default), below 1 trades time "
                        "against the torque term")
    s.add_argument("--tf", type=positive_float, default=None, help="deadline (s)")
    lim = "one number for every joint, or a comma-separated list, one per joint"
    s.add_argument("--vmax", type=limit_values(1), default=None, help=f"rad/s upper velocity limit: {lim}")
    s.add_argument("--vmin", type=limit_values(-1), default=None, help="rad/s lower limit (default -vmax)")
    s.add_argument("--tau-max", type=limit_values(1), default=None, help=f"Nm upper torque limit: {lim}")
    s.add_argument("--tau-min", type=limit_values(-1), default=None, help="Nm lower limit (default -tau-max)")
    s.add_argument("--amax", type=limit_values(1), default=None,
                   help=f"rad/s^2 joint acceleration limit (default: none): {lim}")
    s.add_argument("--amin", type=limit_values(-1), default=None, help="rad/s^2 lower limit (default -amax)")
    s.add_argument("--jmax", type=limit_values(1), default=None,
                   help=f"rad/s^3 joint jerk limit (default: none; third-order solvers, C3 paths): {lim}")
    s.add_argument("--jmin", type=limit_values(-1), default=None, help="rad/s^3 lower limit (default -jmax)")
    s.add_argument("--sd-start", type=path_speed, default=0.0,
                   help="path speed s' at s = 0, in 1/s (s runs from 0 to 1; default 0: at rest)")
    s.add_argument("--sd-end", type=path_speed, default=0.0, help="path speed s' at s = 1 (default 0)")
    s.add_argument("--ref-joint", type=int, default=None, help="1-based reference joint (Singh)")
    s.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="another solver parameter, repeatable (idp: passes, shrink, grid_schedule, tol)")
    s.add_argument("--repeat", type=int, default=1, help="timed solves (median reported)")
    s.add_argument("--json", action="store_true", help="print the result row as one JSON object")
    s.add_argument("--audit", action="store_true", help="also audit the answer densely")
    s.add_argument("--allow-near-singular", action="store_true",
                   help="accept a --path-csv that comes closer to a singularity than the margins")
    s.add_argument("--smooth", type=positive_float, default=None, metavar="TOL",
                   help="fit a --path-csv whose rows are too coarse for their spacing by a smoothing "
                        "spline within TOL (root mean square, the file's units) of the rows")
    s.add_argument("--interp", choices=INTERPS, default=None,
                   help="the spline through a --path-csv's rows: cubic (C2, the default) or quintic "
                        "(C4, needed for jerk limits)")


def cmd_list(args) -> int:
    def fmt(v):
        return ", ".join(f"{x:g}" for x in np.broadcast_to(v, (r.n_joints,)))

    print("robots:")
    for cls in ROBOTS.values():
        r = cls()
        lim = f"torque limits [{fmt(r.default_tau_max)}] Nm, " if r.has_dynamics else ""
        print(f"  {r.describe()}\n      {lim}velocity limits [{fmt(r.default_vmax)}] rad/s")
    print("fixtures:")
    for name, f in ALL_FIXTURES.items():
        path = f()
        size = (f"length {path.length() * 1000:.1f} mm" if path.space == "cartesian"
                else f"joint-space length {path.length():.2f} rad")
        print(f"  {name:12s} {fixture_robot(name):6s} {size}")
    print("solvers:")
    for name, cls in REGISTRY.items():
        s = cls.supports
        caps = ["time"] + (["J(kappa)"] if s.mixed_cost else []) + (["tf"] if s.final_time else [])
        caps += (["torque"] if s.torque_limits else []) + (["velocity"] if s.velocity_limits else [])
        caps += ["acceleration"] if s.accel_limits else []
        caps += (["jerk"] if s.jerk_limits else []) + (["boundary speeds"] if s.boundary_speeds else [])
        defaults = ", ".join(f"{k}={v}" for k, v in cls.params.items())
        missing = cls.unavailable()
        note = f"\n      UNAVAILABLE: {missing}" if missing else ""
        print(f"  {name:15s} [{'/'.join(caps)}] ({defaults}) {cls.description}{note}")
    return 0


def build_problem(args) -> Problem:
    if args.smooth is not None and args.path_csv is None:
        raise ValueError("--smooth applies to a --path-csv, not to a fixture")
    if args.interp is not None and args.path_csv is None:
        raise ValueError("--interp applies to a --path-csv, not to a fixture")
    if args.path_csv is not None and args.jmax is not None and args.interp != "quintic":
        raise ValueError(f"--jmax needs a C3 path: the spline through a --path-csv is "
                         f"{args.interp or 'cubic'} (C2, its third derivative jumps at every "
                         f"row); add --interp quintic")
    interp = args.interp or "cubic"
    if args.robot == "kinematic":  # sized by the path: one joint per q column
        if args.path_csv is None:
            raise ValueError("--robot kinematic takes a joint-space --path-csv (header q1,...,qn)")
        path = load_path(csv=args.path_csv, smooth=args.smooth, interp=interp)
        if path.space != "joint":
            raise ValueError(f"{args.path_csv}: --robot kinematic needs a joint-space path "
                             "(header q1,...,qn)")
        robot = get_robot("kinematic", n_joints=path.points.shape[1])
    else:
        robot = get_robot(args.robot or (fixture_robot(args.fixture) if args.fixture else "delta"))
    path = load_path(fixture=args.fixture, csv=args.path_csv, robot=robot,
                     allow_near_singular=args.allow_near_singular, smooth=args.smooth,
                     interp=interp)
    smoothing = getattr(path, "smoothing", None)
    if smoothing is not None:  # on stderr: --json's line stays the only one on stdout
        print(f"trajbench: {smoothing['report']}", file=sys.stderr)
        if smoothing["warning"]:
            warn(smoothing["warning"])
    n = robot.n_joints
    given = {k: getattr(args, k) for pair in LIMIT_KEYWORDS for k in pair[:2]}
    for opt, v in given.items():
        if isinstance(v, list) and len(v) != n:
            raise ValueError(f"{_option(opt)}: {len(v)} values for {n} joints")
    lone = lone_lower(robot, given, spell=_option)  # never dropped: taken, or refused here
    if lone is not None:
        raise ValueError(lone)
    return Problem.make(robot, path, tau_max=args.tau_max, vmax=args.vmax, kappa=args.kappa,
                        tf=args.tf, tau_min=args.tau_min, vmin=args.vmin, amax=args.amax,
                        amin=args.amin, jmax=args.jmax, jmin=args.jmin, sd_start=args.sd_start,
                        sd_end=args.sd_end)


def _option(keyword: str) -> str:
    return "--" + keyword.replace("_", "-")


def cmd_solve(args) -> int:

    problem = build_problem(args)
    solver = get_solver(args.solver)
    params = {"grid": args.grid}
    if "nv" in REGISTRY[args.solver].params:
        params["nv"] = args.nv
    elif args.nv is not None:
        raise ValueError(f"--nv applies to the DP solvers only, not {args.solver}")
    if args.ref_joint is not None:
        if "ref_joint" not in solver.params:
            raise ValueError(f"--ref-joint applies to singh and singh-modified, not {args.solver}")
        n = problem.robot.n_joints
        if not 1 <= args.ref_joint <= n:
            raise ValueError(f"--ref-joint must be 1..{n}, got {args.ref_joint}")
        params["ref_joint"] = args.ref_joint
    for item in args.param:  # --param KEY=VALUE: any other solver parameter (idp's tol, passes...)
        key, sep, value = item.partition("=")
        if not sep or key not in solver.params or key in ("grid", "nv"):
            valid = ", ".join(k for k in solver.params if k not in ("grid", "nv"))
            raise ValueError(f"--param {item}: not KEY=VALUE with a parameter of {args.solver} "
                             f"({valid or 'it has none besides --grid/--nv'})")
        try:  # the solver's rule for that parameter: a wrong type or value is refused here
            params[key] = solver.check_param(key, param_value(value))
        except ValueError as e:
            raise ValueError(f"--param {item}: {e}") from None
    try:
        solver.check_problem_params(problem, solver.check_params(params))
    except ValueError as e:
        raise ValueError(f"--param: {e}") from None
    fixture = args.fixture or args.path_csv
    row, sol = solve_and_judge(problem, args.solver, fixture, repeat=args.repeat,
                               audit=args.audit, **params)
    if not row.get("message"):
        row.pop("message", None)
    if args.json:
        print(json.dumps(row, default=_jsonable))
    else:
        for k, v in row.items():
            print(f"{k:22s} {v}")
    return 0


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


