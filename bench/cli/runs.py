"""The commands about many problems: run (a sweep or a suite), report, compare, baseline, criterion."""

from __future__ import annotations

import datetime as dt
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from bench import ROOT
from bench.cli.args import csv_list
from bench.criterion.study import check_study_memory, run_sensitivity, run_study
from bench.store.compare import check_tolerance, compare, format_table
from bench.store.table import writable_dir, writable_file
from bench.store.time_verdict import time_verdict
from bench.store.timing import check_factor, time_regressions
from bench.sweep.config import COUNT_MAX, load_config
from bench.sweep.runner import OUT_FILES, run_sweep
from paths import fixture_robots
from paths.random_paths import random_corpus, save_corpus
from robots import get_robot

# REPORT: the report modules (matplotlib, plotly, pandas) are imported lazily, by the commands that
# write a report: they double the start-up of every other command (3.4 s -> 7.6 s measured here)

DEFAULT_CONFIG = ROOT / "bench" / "configs" / "default.toml"
BASELINE_CONFIG = ROOT / "bench" / "configs" / "baseline.toml"
ROBUST_BASELINE_CONFIG = ROOT / "bench" / "configs" / "robustness_baseline.toml"
SUITE_CONFIGS = {"copp-spline": ROOT / "bench" / "configs" / "copp_spline.toml",
                 "copp-spline3": ROOT / "bench" / "configs" / "copp_spline3.toml",
                 "robustness": ROOT / "bench" / "configs" / "robustness.toml"}


@contextmanager
def writing(where: Path | str):
    """An OSError of a write that names no file (a flush past `ulimit -f`, matplotlib's savefig on
    a full disk) is given the folder being written, for the one-line error."""
    try:
        yield
    except OSError as e:
        if e.filename or isinstance(e, BrokenPipeError):
            raise
        raise OSError(e.errno, f"{e.strerror or e} (while writing)", str(where)) from None


def add_commands(sub) -> None:
    r = sub.add_parser("run", help="run a sweep, write results/<run-id>/ and reports/<run-id>/")
    r.add_argument("--config", help="sweep TOML (default bench/configs/default.toml)")
    r.add_argument("--fixtures", help="keep only these fixtures of the config, comma separated")
    r.add_argument("--solvers", help="keep only these solvers of the config, comma separated")
    r.add_argument("--grids", help="keep only these grid sizes (N, or Np for a DP), comma separated")
    r.add_argument("--kappas", help="kappa values in place of the config's, comma separated")
    r.add_argument("--repeat", type=int, help="timed solves per row, the median reported")
    r.add_argument("--jobs", type=int, help="rows solved at once (default: the config's)")
    r.add_argument("--timeout", type=float, help="per-run limit (s)")
    r.add_argument("--out", help="results directory (default results/<timestamp>)")
    r.add_argument("--resume", action="store_true", help="continue the run in --out (or latest)")
    r.add_argument("--executor", choices=["local", "dask"], default="local",
                   help="local child processes (default) or a dask.distributed cluster")
    r.add_argument("--scheduler", help="dask scheduler address (default: a local cluster)")
    r.add_argument("--suite", choices=list(SUITE_CONFIGS),
                   help="a generated benchmark in place of the fixtures (default config "
                        "bench/configs/copp_spline.toml; copp-spline3 adds per-joint jerk limits "
                        "50 U(0.9, 1.1), bench/configs/copp_spline3.toml; robustness: named "
                        "failure cases with expected outcomes, bench/configs/robustness.toml)")
    r.add_argument("--instances", type=int, help="suite instances (default 100)")
    r.add_argument("--seed", type=int, help="suite seed (default 0)")
    r.add_argument("--cases", help="the robustness suite's cases to run, comma separated (default "
                                   "all)")
    r.add_argument("--robot", choices=fixture_robots(),
                   help="run that robot's fixtures (of the config's list, or all it has)")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.add_argument("--audit", action="store_true",
                   help="also audit every answer densely (audit.csv beside results.csv)")

    p = sub.add_parser("report", help="rebuild report.md and plots from a results directory")
    p.add_argument("dir", help="a run's results folder (results/latest: the run it links to)")
    p.add_argument("--out", help="report folder (default reports/<run> for a run in results/, "
                                 "else DIR/report)")

    c = sub.add_parser("compare", help="compare results A with B; exit 1 when B is worse")
    c.add_argument("a", help="results A (a run folder, results.csv or results.parquet)")
    c.add_argument("b", help="results B, compared row by row with A")
    c.add_argument("--tol-gap", type=float, default=0.002,
                   help="how much a row's optimality gap may grow before it is worse (default 0.002)")
    c.add_argument("--time-factor", type=float, metavar="F",
                   help="also flag a solver whose median compute time grew by more than F times "
                        "(runs on the same CPU model only)")

    k = sub.add_parser("criterion", help="study the joint selection rules on a random path corpus")
    k.add_argument("--paths", type=int, default=200, help="random paths in the corpus (default 200)")
    k.add_argument("--seed", type=int, default=0, help="corpus seed (default 0)")
    k.add_argument("--grid", default="40,80,160", help="Np values, comma separated")
    k.add_argument("--nv", default="40,80,320", help="Nv values, paired with --grid")
    k.add_argument("--kappa", default="1,0.5", help="kappa values, comma separated")
    k.add_argument("--ref-grid", type=int, default=800, help="reference optimum grid")
    k.add_argument("--executor", choices=["local", "dask"], default="local",
                   help="local child processes (default) or a dask.distributed cluster")
    k.add_argument("--scheduler", help="dask scheduler address (default: a local cluster)")
    k.add_argument("--jobs", type=int, default=2, help="paths solved at once (default 2)")
    k.add_argument("--out", help="results directory (default results/criterion-seed<S>-n<N>)")
    k.add_argument("--save-corpus", metavar="DIR", help="also write the corpus as CSV files")
    k.add_argument("--no-sensitivity", action="store_true",
                   help="skip the sensitivity variants (vmax 5 and 8, reachable levels, UR5 corpus)")
    k.add_argument("--segment-time", default="path", choices=["path", "eq15"],
                   help="the DPs' segment time: path form (what the referee judges) or eq. (15)")
    k.add_argument("--robot", default="delta", choices=fixture_robots(),
                   help="the corpus is Cartesian for the DELTA, joint-space for an arm")
    k.add_argument("--quiet", action="store_true", help="no progress lines")

    b = sub.add_parser("baseline", help="run the small baseline sweep; compare or --write it")
    b.add_argument("--write", metavar="CSV", help="store the sweep's rows as the new baseline")
    b.add_argument("--against", default=str(ROOT / "results" / "baseline.csv"),
                   help="the baseline the sweep is compared with (default results/baseline.csv)")
    b.add_argument("--write-robustness", metavar="CSV",
                   help="store the robustness subset's rows as its new baseline")
    b.add_argument("--against-robustness",
                   default=str(ROOT / "results" / "robustness_baseline.csv"),
                   help="the robustness subset's baseline: a case one of its solvers got right "
                        "and gets wrong now fails the gate")
    b.add_argument("--tol-gap", type=float, default=0.002,
                   help="how much a row's optimality gap may grow before it fails (default 0.002)")


def cmd_report(args) -> int:
    from bench.report.sweep_report import default_report_dir, write_report  # lazily: see REPORT

    # results/latest (a link) is the run it names: its report goes to that run's folder
    run = Path(args.dir).resolve() if Path(args.dir).is_symlink() else Path(args.dir)
    # checked before the plots are drawn: never a report half written
    given = args.out is not None
    out = writable_dir(args.out if given else default_report_dir(run), "--out" if given else "report")
    with writing(out):
        print(write_report(run, out))
    return 0


def cmd_compare(args) -> int:
    """Every option, both tables and (with --time-factor) both runs' CPUs are checked before the
    first line is printed: a refusal never follows a table."""

    factor = getattr(args, "time_factor", None)
    check_tolerance(args.tol_gap)
    if factor is not None:
        check_factor(factor)
    rows, worse = compare(args.a, args.b, args.tol_gap)
    verdict = None
    if factor is not None:  # said whether it passes or fails: the worst ratio and its row
        table, slower = time_regressions(args.a, args.b, factor)
        verdict = time_verdict(args.a, args.b, factor, table, slower)
        worse += slower
    print(format_table(rows))
    if verdict is not None:
        print(f"\n{verdict}")
    if worse:
        print(f"\n{len(worse)} row(s) worse in B than in A (tolerance {args.tol_gap:g}):")
        for w in worse:
            print(f"  {w}")
        return 1
    print(f"\nno row worse (tolerance {args.tol_gap:g}); {len(rows)} rows compared")
    return 0


def cmd_run(args) -> int:

    overrides = {"fixtures": csv_list(args.fixtures, option="--fixtures"),
                 "solvers": csv_list(args.solvers, option="--solvers"),
                 "grids": csv_list(args.grids, int, "--grids"),
                 "kappas": csv_list(args.kappas, float, "--kappas"),
                 "repeat": args.repeat, "jobs": args.jobs, "timeout_s": args.timeout,
                 "suite": args.suite, "instances": args.instances, "seed": args.seed,
                 "cases": csv_list(args.cases, option="--cases"),
                 "robot": args.robot}
    config = args.config or (SUITE_CONFIGS[args.suite] if args.suite else DEFAULT_CONFIG)
    cfg = load_config(config, overrides)  # rejected here, before anything runs
    from bench.report.sweep_report import write_report  # lazily: see REPORT

    results = ROOT / "results"
    latest = results / "latest"
    if args.resume and args.out is not None and not Path(args.out).exists():
        raise ValueError(f"--resume: {args.out}: no such run folder to continue")
    if args.out is not None:
        writable_dir(args.out, "--out")  # an empty --out is refused, not the default
        out = Path(args.out)
    elif args.resume and latest.exists():
        out = latest.resolve()
    elif args.resume:
        raise ValueError("--resume: no --out given and no results/latest run to continue")
    else:
        out = new_run_dir(results)
    default = out.resolve().parent == results.resolve()
    report_dir = ROOT / "reports" / out.name if default else out / "report"
    writable_dir(out, "--out" if args.out is not None else "the run folder", files=OUT_FILES,
                 dirs=("profiles",))
    writable_dir(report_dir, "the report folder")  # before the sweep, not after it
    with writing(out):
        run_sweep(cfg, out, resume=args.resume, quiet=args.quiet, executor=args.executor,
                  scheduler=args.scheduler, audit=args.audit)
    if default:  # replaced atomically: two runs ending together never find it half made
        tmp = results / f".latest-{os.getpid()}"
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        os.symlink(out.name, tmp)
        os.replace(tmp, latest)
    with writing(report_dir):
        report = write_report(out, report_dir)
    print(f"results: {out / 'results.csv'}\nreport:  {report}")
    return 0


def new_run_dir(results: Path) -> Path:
    """results/<timestamp>, or <timestamp>-2, -3... when another run took that second: claimed by
    an atomic mkdir, so two runs started together never share a folder."""
    writable_dir(results, "the results folder")
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    for i in range(1, 1000):
        out = results / (stamp if i == 1 else f"{stamp}-{i}")
        try:
            out.mkdir(parents=True)
            return out
        except FileExistsError:
            continue
    raise ValueError(f"{results}: a thousand runs started in the second {stamp}; pass --out")


def cmd_baseline(args) -> int:
    """The baseline sweep against --against, and the robustness subset against
    --against-robustness: exit 1 when either is worse (or, with --write / --write-robustness,
    store that part's rows instead of comparing it)."""
    import tempfile


    check_tolerance(args.tol_gap)
    for option in ("write", "write_robustness"):  # checked before the sweeps, not after them
        if getattr(args, option, None):
            writable_file(getattr(args, option), "--" + option.replace("_", "-"))
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for config, write, against, name in (
                (BASELINE_CONFIG, args.write, args.against, "baseline"),
                (ROBUST_BASELINE_CONFIG, getattr(args, "write_robustness", None),
                 getattr(args, "against_robustness", None), "robustness")):
            failed |= _baseline_part(config, write, against, Path(tmp) / name, args.tol_gap)
    return 1 if failed else 0


def _baseline_part(config: Path, write, against, out: Path, tol: float) -> bool:
    """One part of the gate; True when it is worse than its baseline."""
    import shutil


    run = run_sweep(load_config(config), out, quiet=True, save_profiles=False)
    if write:
        with writing(write):
            shutil.copy(run / "results.csv", write)
        print(f"{config.stem}: rows written to {write}")
        return False
    rows, worse = compare(against, run, tol)
    print(f"{config.stem} against {against}:\n{format_table(rows)}")
    if worse:
        print(f"\n{config.stem}: worse than the baseline:\n  " + "\n  ".join(worse),
              file=sys.stderr)
    return bool(worse)


def _criterion_options(args) -> tuple[list, list]:
    """The study's (grid, nv) pairs and kappas, every option checked (one line naming it) before
    any file is made: no repeated value (it would write each row twice), a seed numpy takes, a
    reference grid and DP grids this machine has the memory for."""

    grids, nvs = csv_list(args.grid, int, "--grid"), csv_list(args.nv, int, "--nv")
    kappas = csv_list(args.kappa, float, "--kappa")
    if not grids or len(grids) != len(nvs):
        raise ValueError("--grid and --nv must list the same number of values")
    for opt, vals in (("--grid", grids), ("--nv", nvs)):
        if any(g < 2 for g in vals):
            raise ValueError(f"{opt}: grid sizes must be at least 2, got {min(vals)}")
    pairs = list(zip(grids, nvs, strict=True))
    for i, pair in enumerate(pairs):
        if pair in pairs[:i]:
            raise ValueError(f"--grid/--nv: the pair {pair[0]} x {pair[1]} is listed twice")
    if not kappas or any(not 0 <= k <= 1 for k in kappas):
        raise ValueError(f"--kappa: kappa values must lie in [0, 1], got {args.kappa!r}")
    for i, k in enumerate(kappas):
        if k in kappas[:i]:
            raise ValueError(f"--kappa: {k:g} is listed twice (in {args.kappa!r})")
    for opt, v, low, high in (("--paths", args.paths, 1, COUNT_MAX["instances"]),
                              ("--jobs", args.jobs, 1, COUNT_MAX["jobs"]),
                              ("--seed", args.seed, 0, COUNT_MAX["seed"]),
                              ("--ref-grid", args.ref_grid, 2, None)):
        if v < low:
            raise ValueError(f"{opt} must be at least {low}, got {v}")
        if high is not None and v > high:
            raise ValueError(f"{opt} must be at most {high}, got {v}")
    check_study_memory(pairs, kappas, args.ref_grid, args.robot)
    return pairs, kappas


def cmd_criterion(args) -> int:
    from bench.report.criterion import write_criterion_report  # lazily: see REPORT

    pairs, kappas = _criterion_options(args)
    name = f"criterion-seed{args.seed}-n{args.paths}" + ("" if args.robot == "delta" else f"-{args.robot}")
    given = args.out is not None
    out = Path(writable_dir(args.out, "--out")) if given else ROOT / "results" / name
    report_dir = out / "report" if given else ROOT / "reports" / name
    writable_dir(out, "--out" if given else "the results folder",
                 files=("criterion.csv", "study.json", ".lock"), dirs=("variants",))
    writable_dir(report_dir, "the report folder")
    if args.save_corpus:
        if args.robot != "delta":
            raise ValueError("--save-corpus writes the DELTA's Cartesian corpus only")
        writable_dir(args.save_corpus, "--save-corpus")

        with writing(args.save_corpus):
            save_corpus(random_corpus(args.paths, args.seed, get_robot("delta")), args.save_corpus)
    with writing(out):
        csv_file = run_study(args.paths, args.seed, grids=pairs, kappas=kappas, out_dir=out,
                             executor=args.executor, scheduler=args.scheduler, jobs=args.jobs,
                             ref_grid=args.ref_grid, progress=not args.quiet, robot=args.robot,
                             segment_time=args.segment_time)
        variants = None
        if args.robot == "delta" and not args.no_sensitivity:
            variants = run_sensitivity(args.paths, args.seed, out, ref_grid=args.ref_grid,
                                       executor=args.executor, scheduler=args.scheduler,
                                       jobs=args.jobs, progress=not args.quiet,
                                       segment_time=args.segment_time)
    with writing(report_dir):
        report = write_criterion_report(csv_file, report_dir, variants)
    print(f"results: {csv_file}\nreport:  {report}")
    return 0


COMMANDS = {"run": cmd_run, "report": cmd_report, "compare": cmd_compare, "baseline": cmd_baseline,
            "criterion": cmd_criterion}
