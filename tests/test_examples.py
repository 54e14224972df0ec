"""The sample inputs of examples/ are what the docs say they are, and the DELTA's workspace table
of docs/constraints.md is what `--path-csv` accepts."""

from __future__ import annotations

import re

import numpy as np
import pytest

from bench import ROOT
from bench.sweep.config import load_config
from paths import PathError, load_path, write_path_csv
from robots import get_robot

EX = ROOT / "examples"


def _workspace_table() -> list[tuple[float, float, float]]:
    """(radius, z_low, z_high) per row of docs/constraints.md's workspace table."""
    text = (ROOT / "docs" / "constraints.md").read_text()
    section = text.split("### The DELTA's workspace", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| ([\d.]+) m \| (−?[\d.]+) m \| (−?[\d.]+) m \|$", section, re.M)
    assert len(rows) >= 2, "the workspace table is gone from docs/constraints.md"
    return [tuple(float(x.replace("−", "-")) for x in r) for r in rows]


def _csv(tmp_path, name, points):
    f = tmp_path / f"{name}.csv"
    write_path_csv(f, points)
    return str(f)


def _helix(r, z_low, z_high, turns=4, n=400):
    t = np.linspace(0, 1, n)
    a = 2 * np.pi * turns * t
    return np.stack([r * np.cos(a), r * np.sin(a), z_low + (z_high - z_low) * t], 1)


@pytest.mark.parametrize("row", _workspace_table(), ids=lambda r: f"r{r[0]}")
def test_the_stated_cylinder_is_accepted_and_is_tight(row, tmp_path):
    """A helix on the cylinder's wall, one inside it and its axis are accepted as user paths; a
    circle 2 cm outside it at its lower end, its wall 1 cm below that end and its axis 1 cm above
    its top are refused: the stated figures are the edge, not a guess well inside it."""
    r, lo, hi = row
    delta = get_robot("delta")
    for pts in (_helix(r, lo, hi), _helix(r / 2, lo, hi), _helix(0.0, lo, hi, turns=0)):
        load_path(csv=_csv(tmp_path, "in", pts), robot=delta)
    outside = _helix(r + 0.02, lo, lo, turns=1)
    below = _helix(r, lo - 0.01, lo - 0.01, turns=1)
    above = np.array([[0, 0, hi + 0.005], [0, 0, hi + 0.01], [0, 0, hi + 0.015], [0.0, 0, hi + 0.02]])
    for name, pts in (("outside", outside), ("below", below), ("above", above)):
        with pytest.raises(PathError):
            load_path(csv=_csv(tmp_path, name, pts), robot=delta)


def test_samples_load_as_the_docs_say():
    path = load_path(csv=str(EX / "delta_pick.csv"), robot=get_robot("delta"))
    assert path.space == "cartesian"
    p = path(np.linspace(0, 1, 201))
    r = np.hypot(p[:, 0], p[:, 1])
    assert any(r.max() <= R and lo <= p[:, 2].min() and p[:, 2].max() <= hi  # inside a cylinder
               for R, lo, hi in _workspace_table())
    joint = load_path(csv=str(EX / "joint_path.csv"))
    assert joint.space == "joint" and joint.points.shape[1] == 3
    panda = load_path(csv=str(EX / "panda_path.csv"), robot=get_robot("panda"))
    assert panda.points.shape[1] == 7
    cfg = load_config(EX / "sweep.toml")
    assert len(cfg.tasks()) == 10  # the README says 10 rows
