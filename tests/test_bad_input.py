"""Input that cannot crash or exhaust the suite (issue 9, items 8, 9, 11-13): each is refused with
exit 2 and one line naming the file, line, option or key -- or, where the input is fine (a BOM),
accepted."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_check import refused

from bench.cli import main
from bench.judge.row import BYTES_PER_NODE, MemoryLimitError, check_memory, machine_memory
from bench.sweep.config import ConfigError, load_config
from paths import write_path_csv
from solvers import REGISTRY

ROOT = Path(__file__).resolve().parent.parent
ARCH_CSV = "x,y,z\n0,0,-0.40\n0.02,0.01,-0.41\n0.04,0.01,-0.42\n0.06,0,-0.42\n"




# --- 8. memory: estimated before anything is allocated -----------------------------------------
@pytest.mark.parametrize("argv", [["--solver", "shin", "--grid", "200000", "--nv", "5000"],
                                  ["--solver", "copp-ra", "--grid", "1000000000"]])
def test_a_problem_too_large_for_the_machine_is_refused_with_the_estimate(capsys, argv):
    refused(capsys, ["solve", "--fixture", "arch", *argv], "GB (estimate)", "25%")


def test_a_config_grid_too_large_is_refused_at_load(tmp_path):
    f = tmp_path / "big.toml"
    f.write_text("[solvers.copp-ra]\ngrids = [1000000000]\n")
    with pytest.raises(MemoryLimitError, match="solvers.copp-ra.grids: copp-ra at grid 1000000000"):
        load_config(f)
    f.write_text("[reference]\ngrid = 100000000\n[solvers.copp-ra]\ngrids = [100]\n")
    with pytest.raises(MemoryLimitError, match="reference: socp-clarabel"):
        load_config(f)


# The peak is read from /proc/self/status (VmHWM) after resetting it through clear_refs: the
# getrusage maximum survives exec and so starts at the (large) pytest parent's size.  The child
# locks its pages as they are touched (mlockall, MCL_ONFAULT: nothing is pre-faulted), so that no
# page of its own can be swapped or reclaimed and faulted in again: the peak is then this process's
# own memory, whatever the other processes on the machine use.
_PEAK = """
import ctypes, os, sys
from bench.judge.row import solve_and_judge
from solvers.problem import Problem
from paths import get_fixture
from robots import get_robot

def kb(field):
    for line in open("/proc/self/status"):
        if line.startswith(field):
            return int(line.split()[1])

name, grid, nv = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
p = Problem.make(get_robot("delta"), get_fixture("arch"), kappa=float(sys.argv[4]))
small, big = ({"nv": 20}, {"nv": nv}) if nv else ({}, {})
solve_and_judge(p, name, "arch", grid=20, warmup=False, **small)
libc = ctypes.CDLL(None, use_errno=True)
if libc.mlockall(1 | 2 | 4) != 0:  # MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT
    print("unlocked", os.strerror(ctypes.get_errno()).replace(" ", "_"))
    sys.exit()
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # resets VmHWM to the current RSS
base = kb("VmRSS:")
row, _ = solve_and_judge(p, name, "arch", grid=grid, warmup=False, **big)
print(row["status"], (kb("VmHWM:") - base) * 1024)
"""


@pytest.mark.parametrize("name, grid, nv, kappa", [("shin", 1000, 1000, 0.5),
                                                   ("copp-ra", 60000, 0, 1.0),
                                                   ("socp-clarabel", 6000, 0, 0.5),
                                                   ("idp", 10000, 12, 0.5)])
@pytest.mark.skipif(not os.path.exists("/proc/self/clear_refs"), reason="Linux /proc needed")
def test_the_memory_estimate_bounds_the_measured_peak(name, grid, nv, kappa):
    """The estimate is an upper bound of the peak a solve and its judging really add, and not a
    wild one (within 4x), so the refusal is neither unsafe nor needlessly strict."""
    res = subprocess.run([sys.executable, "-c", _PEAK, name, str(grid), str(nv), str(kappa)],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    status, peak = res.stdout.split()
    if status == "unlocked":
        pytest.skip(f"mlockall refused ({peak}): an unlocked peak would depend on the memory other "
                    "processes use (raise ulimit -l or run with CAP_IPC_LOCK)")
    assert status == "optimal", res.stderr
    estimate = REGISTRY[name].memory_estimate(grid, nv or None) + BYTES_PER_NODE * (grid + 1)
    assert int(peak) <= estimate <= 4 * int(peak), (int(peak), estimate)


def test_the_share_is_of_this_machine():
    have = machine_memory()
    grid = int(0.25 * have / (REGISTRY["copp-ra"].bytes_per_node + BYTES_PER_NODE))
    check_memory("copp-ra", grid // 2)  # half the share: fine
    with pytest.raises(MemoryLimitError):
        check_memory("copp-ra", grid * 2)


# --- 9. only regular files, of a sane size --------------------------------------------------------
def test_dev_zero_a_fifo_and_a_huge_file_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    huge = tmp_path / "huge.csv"
    with open(huge, "wb") as f:
        f.truncate(51 * 2**20)  # sparse: 51 MB that take no disk
    for target, needle in (("/dev/zero", "not a regular file"), (str(fifo), "not a regular file"),
                           (str(huge), "over the 50 MB limit")):
        res = subprocess.run([sys.executable, "-m", "bench", "solve", "--solver", "copp-ra",
                              "--path-csv", target], cwd=ROOT, capture_output=True, text=True,
                             timeout=60)
        assert res.returncode == 2 and needle in res.stderr and target in res.stderr, res.stderr
    res = subprocess.run([sys.executable, "-m", "bench", "run", "--config", "/dev/zero"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "/dev/zero: not a regular file" in res.stderr


# --- 11. TOML: unknown keys, wrong types, repeats --------------------------------------------------
GOOD = '[solvers.copp-ra]\ngrids = [100]\n'


@pytest.mark.parametrize("text, needle", [
    ('kappa = [0.5]\n' + GOOD, "unknown key 'kappa'"),
    ('repet = 7\n' + GOOD, "unknown key 'repet'"),
    ('fixtures = "arch"\n' + GOOD, "fixtures must be a non-empty list of a fixture name, got 'arch'"),
    ('repeat = 2.7\n' + GOOD, "repeat must be a whole number in 1..1000, got 2.7"),
    ('repeat = true\n' + GOOD, "repeat must be a whole number in 1..1000, got True"),
    ('jobs = 0\n' + GOOD, "jobs must be a whole number in 1..256, got 0"),
    ('kappas = [1, 1.0]\n' + GOOD, "kappas: 1.0 is listed twice"),
    ('fixtures = ["arch", "arch"]\n' + GOOD, "fixtures: 'arch' is listed twice"),
    ('[solvers.copp-ra]\ngrids = [100, 100]\n', "solvers.copp-ra.grids: 100 is listed twice"),
    ('[solvers.shin]\ngrids = [[40, 40], [40, 40]]\n', "solvers.shin.grids: [40, 40] is listed twice"),
    ('[solvers.copp-ra]\ngrids = [100]\ngrid = 3\n', "unknown key 'solvers.copp-ra.grid'"),
    ('timeout_s = nan\n' + GOOD, "timeout_s must be a number of seconds in (0, 86400] (one day), got nan"),
    ('timeout_s = 0\n' + GOOD, "timeout_s must be a number of seconds in (0, 86400] (one day), got 0"),
    ('[reference]\ngrid = 3\n' + GOOD, "reference.grid must be a whole number >= 8, got 3"),
    ('[reference]\ngird = 100\n' + GOOD, "unknown key 'reference.gird'"),
    ('[reference]\nsecond_grid = 1.5\n' + GOOD, "reference.second_grid must be a whole number"),
])
def test_bad_config_keys_types_and_repeats_are_refused_naming_the_key(tmp_path, text, needle):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert needle in str(e.value) and str(f) in str(e.value)


@pytest.mark.parametrize("option, value, needle", [
    ("--kappas", "1,1.0", "--kappas: 1.0 is listed twice"),
    ("--kappas", "nan", "--kappas: nan is not a number in [0, 1]"),
    ("--fixtures", "arch,arch", "--fixtures: 'arch' is listed twice"),
    ("--grids", "abc", "--grids: expected comma-separated int values"),
    ("--repeat", "0", "--repeat must be a whole number in 1..1000"),
    ("--jobs", "0", "--jobs must be a whole number in 1..256"),
])
def test_bad_run_options_are_refused_naming_the_option(capsys, tmp_path, option, value, needle):
    refused(capsys, ["run", "--config", str(ROOT / "bench" / "configs" / "baseline.toml"),
                      "--out", str(tmp_path / "o"), option, value], needle)
    assert not (tmp_path / "o").exists()


# --- 12. the smaller items ---------------------------------------------------------------------------
def test_an_empty_fixture_name_isrefused(capsys):
    refused(capsys, ["solve", "--solver", "copp-ra", "--fixture", ""], "unknown fixture ''")


def test_a_utf8_bom_csv_reads_like_the_same_file_without_it(tmp_path, capsys):
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text(ARCH_CSV)
    bom.write_bytes(b"\xef\xbb\xbf" + ARCH_CSV.encode())
    out = []
    for f in (plain, bom):
        capsys.readouterr()
        assert main(["solve", "--solver", "copp-ra", "--grid", "50", "--path-csv", str(f),
                     "--json"]) == 0
        out.append(__import__("json").loads(capsys.readouterr().out))
    assert out[0]["status"] == out[1]["status"] == "optimal"
    assert out[0]["cost"] == out[1]["cost"]


def test_non_utf8_and_huge_coordinates_name_the_file_and_line(tmp_path, capsys):
    latin = tmp_path / "latin.csv"
    latin.write_bytes(ARCH_CSV.replace("0.06,0,", "0.06,0,\xb5").encode("latin-1"))
    refused(capsys, ["solve", "--solver", "copp-ra", "--path-csv", str(latin)],
             f"{latin}: line 5: not UTF-8 text")
    big = tmp_path / "big.csv"
    big.write_text(ARCH_CSV.replace("0.04,0.01", "1e300,0.01"))
    refused(capsys, ["solve", "--solver", "copp-ra", "--path-csv", str(big)],
             f"{big}: line 4: column x = 1e300 m is out of range")
    toml = tmp_path / "latin.toml"
    toml.write_bytes(b"# \xb5\n" + GOOD.encode())
    refused(capsys, ["run", "--config", str(toml)], f"{toml}: line 1: not UTF-8 text")


def test_report_onto_an_existing_file_or_from_nothing_isrefused(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    refused(capsys, ["report", str(run)], "no results.csv")
    (run / "results.csv").write_text((ROOT / "results" / "baseline.csv").read_text())
    target = tmp_path / "taken"
    target.write_text("mine")
    refused(capsys, ["report", str(run), "--out", str(target)], "exists and is not a directory")
    assert target.read_text() == "mine"


# --- 13. paths that touch a singularity --------------------------------------------------------
def test_a_path_to_a_stretched_leg_is_refused_unless_allowed(tmp_path, capsys, robot):
    """Straight down to z = -0.5467, where the legs stretch out (|det D| -> 0): copp-ra would call
    it optimal while the referee has to slow the profile by orders of magnitude."""
    f = tmp_path / "down.csv"
    write_path_csv(f, np.array([[0, 0, -0.40], [0, 0, -0.45], [0, 0, -0.50], [0, 0, -0.5467]]))
    det_d, _ = robot.singularity_measures(np.array([[0, 0, -0.5467]]))
    assert det_d[0] < 0.1 * robot.MIN_DET_D  # the point really is near-singular
    refused(capsys, ["solve", "--solver", "copp-ra", "--path-csv", str(f)],
             str(f), "line 5: point (0.0000, 0.0000, -0.5467) m", "near a singularity", "|det D|")
    capsys.readouterr()
    assert main(["solve", "--solver", "copp-ra", "--grid", "50", "--path-csv", str(f),
                 "--allow-near-singular", "--json"]) == 0


def test_every_fixture_keeps_the_singularity_margins(robot):
    from paths import FIXTURES, check_singularities, get_fixture

    for name in FIXTURES:
        check_singularities(get_fixture(name), robot)  # raises if one did not
