"""A limit is never dropped: every limit option of `solve`, alone and in every pair, and every key
of a sweep's [limits] table, either reaches the problem the solvers and the referee read (the
value given, the other side at its documented default) or is refused with one line naming it.

The rule checked here is written down independently of the code: torque and velocity have robot
defaults, so a lower limit alone pairs with the default upper; acceleration and jerk have none,
and a limit is a row with two finite sides, so a lower one alone is refused ("--jmin needs
--jmax")."""

import argparse
import itertools

import numpy as np
import pytest

from bench.cli import main
from bench.cli.solve import add_commands, build_problem
from bench.sweep.config import ConfigError, load_config
from bench.sweep.runner import make_problem

# option -> (value, Problem field it must land in); each differs from every default
GIVEN = {"tau_max": (25.0, "tau_hi"), "tau_min": (-21.0, "tau_lo"), "vmax": (15.0, "v_hi"),
         "vmin": (-12.0, "v_lo"), "amax": (400.0, "a_hi"), "amin": (-300.0, "a_lo"),
         "jmax": (5e4, "j_hi"), "jmin": (-4e4, "j_lo")}
UPPER = {"tau_min": "tau_max", "vmin": "vmax", "amin": "amax", "jmin": "jmax"}
LOWER = {v: k for k, v in UPPER.items()}
NO_DEFAULT_UPPER = {"amin", "jmin"}  # acceleration and jerk limits exist only when stated
DEFAULTS = {"tau_hi": 35.2, "v_hi": 20.0}  # the DELTA's (robots/delta.py)
SUBSETS = [(o,) for o in GIVEN] + list(itertools.combinations(GIVEN, 2))


def _refusal(subset) -> str | None:
    """The lower limit of `subset` that must be refused, with the upper it needs."""
    for o in subset:
        if o in NO_DEFAULT_UPPER and UPPER[o] not in subset:
            return f"{o} needs {UPPER[o]}"
    return None


def _check_problem(p, subset) -> None:
    """Every given value in its field; the other side at its documented default."""
    for o in subset:
        value, fld = GIVEN[o]
        assert np.array_equal(getattr(p, fld), np.full(3, value)), (o, getattr(p, fld))
    for o in subset:
        if o in UPPER and UPPER[o] not in subset:  # a lower alone: the robot's default upper
            fld = GIVEN[UPPER[o]][1]
            assert np.array_equal(getattr(p, fld), np.full(3, DEFAULTS[fld])), (o, fld)
        if o in LOWER and LOWER[o] not in subset:  # an upper alone: the lower is minus it
            fld = GIVEN[LOWER[o]][1]
            assert np.array_equal(getattr(p, fld), np.full(3, -GIVEN[o][0])), (o, fld)


def _solve_args(subset) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_commands(p.add_subparsers(dest="cmd"))
    argv = ["solve", "--fixture", "arch", "--solver", "socp3-clarabel"]
    argv += [f"--{o.replace('_', '-')}={GIVEN[o][0]:g}" for o in subset]
    return p.parse_args(argv)


@pytest.mark.parametrize("subset", SUBSETS, ids="+".join)
def test_every_limit_option_alone_and_in_pairs_takes_effect_or_is_refused(subset):
    why = _refusal(subset)
    if why is None:
        _check_problem(build_problem(_solve_args(subset)), subset)
        return
    lo, hi = why.split(" needs ")
    with pytest.raises(ValueError) as e:
        build_problem(_solve_args(subset))
    msg = str(e.value)
    assert msg.startswith(f"--{lo.replace('_', '-')} needs --{hi.replace('_', '-')}:"), msg
    assert "\n" not in msg


@pytest.mark.parametrize("subset", SUBSETS, ids="+".join)
def test_every_limits_key_of_a_sweep_alone_and_in_pairs_takes_effect_or_is_refused(tmp_path,
                                                                                   subset):
    f = tmp_path / "c.toml"
    f.write_text('fixtures = ["arch"]\nkappas = [1.0]\n[solvers.socp3-clarabel]\ngrids = [60]\n'
                 "[limits]\n" + "".join(f"{o} = {GIVEN[o][0]!r}\n" for o in subset))
    why = _refusal(subset)
    if why is None:
        cfg = load_config(f)
        assert cfg.limits == {o: GIVEN[o][0] for o in subset}
        assert all(t["limits"] == cfg.limits for t in cfg.tasks())
        _check_problem(make_problem("arch", 1.0, cfg.limits), subset)
        return
    lo, hi = why.split(" needs ")
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert str(e.value).startswith(f"{f}: limits.{lo} needs limits.{hi}:"), str(e.value)


def test_a_lower_jerk_limit_alone_is_refused_not_solved_without_it(capsys):
    """The reported case: `solve --jmin=-3000` answered optimal at the unlimited cost."""
    argv = ["solve", "--fixture", "arch", "--solver", "socp3-clarabel", "--jmin=-3000"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajbench: error: --jmin needs --jmax"), err


@pytest.mark.parametrize("subset", SUBSETS, ids="+".join)
def test_every_limits_key_of_a_path_entry_alone_and_in_pairs_takes_effect_or_is_refused(tmp_path,
                                                                                       subset):
    """A [[paths]] entry's own limits table, by the same rule: every row of the entry carries
    them and its problem holds them, or the file is refused naming the entry's key."""
    f = tmp_path / "c.toml"
    f.write_text('kappas = [1.0]\n[solvers.toppra]\ngrids = [60]\n[[paths]]\nname = "a"\n'
                 'fixture = "arch"\nsolvers.socp3-clarabel = {grids = [60]}\n[paths.limits]\n'
                 + "".join(f"{o} = {GIVEN[o][0]!r}\n" for o in subset))
    why = _refusal(subset)
    if why is None:
        cfg = load_config(f)
        want = {o: GIVEN[o][0] for o in subset}
        assert [t["limits"] for t in cfg.tasks()] == [want]
        t = cfg.tasks()[0]
        _check_problem(make_problem(t["fixture"], 1.0, t["limits"], t["path"]), subset)
        return
    lo, hi = why.split(" needs ")
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert str(e.value).startswith(f"{f}: paths.a.limits.{lo} needs paths.a.limits.{hi}:"), str(e.value)
