"""The trajbench command line: list, solve, run, report, compare, baseline."""

from __future__ import annotations

import argparse
import json
import sys

from bench.problem import Problem
from paths import FIXTURES, PathError, load_path
from robots import ROBOTS, get_robot


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 2:
        raise argparse.ArgumentTypeError(f"must be at least 2, got {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {v}")
    return v


def _kappa(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0 <= v <= 1:
        raise argparse.ArgumentTypeError(f"kappa must lie in [0, 1], got {v}")
    return v


def cmd_list(args) -> int:
    from solvers import REGISTRY

    print("robots:")
    for cls in ROBOTS.values():
        print(f"  {cls().describe()}")
    print("fixtures:")
    for name, f in FIXTURES.items():
        print(f"  {name:8s} length {f().length() * 1000:.1f} mm")
    print("solvers:")
    for name, cls in REGISTRY.items():
        s = cls.supports
        caps = ["time"] + (["J(kappa)"] if s.mixed_cost else []) + (["tf"] if s.final_time else [])
        caps += (["torque"] if s.torque_limits else []) + (["velocity"] if s.velocity_limits else [])
        caps += ["acceleration"] if s.accel_limits else []
        defaults = ", ".join(f"{k}={v}" for k, v in cls.params.items())
        print(f"  {name:15s} [{'/'.join(caps)}] ({defaults}) {cls.description}")
    return 0


def build_problem(args) -> Problem:
    robot = get_robot(args.robot)
    path = load_path(fixture=args.fixture, csv=args.path_csv, robot=robot,
                     allow_near_singular=args.allow_near_singular)
    return Problem.make(robot, path, tau_max=args.tau_max, vmax=args.vmax, kappa=args.kappa,
                        tf=args.tf)


def cmd_solve(args) -> int:
    from bench.evaluate import solve_and_judge
    from solvers import REGISTRY, get_solver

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
    fixture = args.fixture or args.path_csv
    row, sol = solve_and_judge(problem, args.solver, fixture, repeat=args.repeat, **params)
    if not row.get("message"):
        row.pop("message", None)
    if args.json:
        print(json.dumps(row, default=_jsonable))
    else:
        for k, v in row.items():
            print(f"{k:22s} {v}")
    return 0


def _jsonable(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="trajbench", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="robots, fixtures and solvers")

    s = sub.add_parser("solve", help="solve one problem and print the referee's verdict")
    src = s.add_mutually_exclusive_group(required=True)
    src.add_argument("--fixture")
    src.add_argument("--path-csv")
    s.add_argument("--solver", required=True)
    s.add_argument("--robot", default="delta")
    s.add_argument("--grid", type=_positive_int, default=None, help="path segments")
    s.add_argument("--nv", type=_positive_int, default=None, help="DP velocity levels")
    s.add_argument("--kappa", type=_kappa, default=1.0)
    s.add_argument("--tf", type=_positive_float, default=None, help="deadline (s)")
    s.add_argument("--vmax", type=_positive_float, default=None, help="rad/s, every joint")
    s.add_argument("--tau-max", type=_positive_float, default=None, help="Nm, every joint")
    s.add_argument("--ref-joint", type=int, default=None, help="1-based reference joint (Singh)")
    s.add_argument("--repeat", type=int, default=1, help="timed solves (median reported)")
    s.add_argument("--json", action="store_true")
    s.add_argument("--allow-near-singular", action="store_true",
                   help="accept a --path-csv that comes closer to a singularity than the margins")

    from bench import runner_cli

    runner_cli.add_commands(sub)
    args = p.parse_args(argv)
    if args.cmd == "solve" and args.repeat < 1:
        p.error("--repeat must be at least 1")
    try:
        if args.cmd == "list":
            return cmd_list(args)
        if args.cmd == "solve":
            return cmd_solve(args)
        return runner_cli.dispatch(args)
    except (PathError, ValueError) as e:
        print(f"trajbench: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # every row written so far is whole; --resume continues the run
        print("trajbench: interrupted; the rows finished so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
