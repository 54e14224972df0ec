"""A seeded corpus of random rest-to-rest DELTA paths (issue 5).

Path i of seed S is drawn from its own generator `default_rng([S, i])`, so the corpus is the same on
every machine and any single path can be rebuilt alone (a worker needs only (S, i)).  A path is a
natural C2 cubic spline (`SplinePath`, chord-length parameter) through 3-6 random waypoints in a box
inside the workspace, kept only if along 401 samples it is reachable, a margin away from both kinds
of singularity, 0.1-0.5 m long, and moves every joint (each joint's sum of absolute angle differences
at least MIN_JOINT_TRAVEL_DEG).  Saved as CSV (201 samples with their s), it reads back as a user
path with the same curve and parametrisation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from paths.csv_path import SplinePath, read_path_csv, write_path_csv
from robots.base import Robot, UnreachableError

BOX_LO = np.array([-0.15, -0.15, -0.46])
BOX_HI = np.array([0.15, 0.15, -0.28])
LENGTH = (0.1, 0.5)
MIN_JOINT_TRAVEL_DEG = 3.0
MAX_TRIES = 1000


def path_ok(path: SplinePath, robot: Robot, n: int = 401) -> bool:
    s = np.linspace(0, 1, n)
    p = path(s)
    try:
        q = robot.inverse_kinematics(p)
        margins = robot.singularity_margins(p)
    except UnreachableError:
        return False
    if any(values.min() < floor for values, floor in margins.values()):
        return False
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    if not LENGTH[0] <= length <= LENGTH[1]:
        return False
    travel = np.rad2deg(np.abs(np.diff(q, axis=0)).sum(axis=0))
    return bool(np.all(travel >= MIN_JOINT_TRAVEL_DEG))


def random_path(seed: int, index: int, robot: Robot) -> SplinePath:
    rng = np.random.default_rng([seed, index])
    for _ in range(MAX_TRIES):
        k = int(rng.integers(3, 7))
        pts = BOX_LO + rng.random((k, 3)) * (BOX_HI - BOX_LO)
        if np.min(np.linalg.norm(np.diff(pts, axis=0), axis=1)) < 0.02:
            continue
        path = SplinePath(f"rand-{seed}-{index:04d}", pts)
        if path_ok(path, robot):
            return path
    raise RuntimeError(f"no admissible random path for seed {seed}, index {index}")


def random_corpus(n: int, seed: int, robot: Robot) -> list[SplinePath]:
    return [random_path(seed, i, robot) for i in range(n)]


def save_corpus(paths: list[SplinePath], folder: str | Path, samples: int = 201) -> list[Path]:
    """One CSV per path: `samples` points with their s, so the file reads back as the same curve
    with the same parametrisation (a user CSV needs >= 4 rows; a corpus path may have 3 waypoints)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    s = np.linspace(0, 1, samples)
    files = []
    for p in paths:
        f = folder / f"{p.name}.csv"
        write_path_csv(f, p(s), s)
        files.append(f)
    return files


def load_corpus(folder: str | Path) -> list[SplinePath]:
    return [read_path_csv(f) for f in sorted(Path(folder).glob("*.csv"))]


JOINT_MARGIN = 0.25  # joint-space waypoints stay this share of each joint's range inside its limits


def joint_path_ok(path: SplinePath, robot: Robot, n: int = 401) -> bool:
    """Inside the joint limits all along (a spline overshoots its waypoints) and moving every
    joint by at least MIN_JOINT_TRAVEL_DEG."""
    q = path(np.linspace(0, 1, n))
    try:
        robot.inverse_kinematics(q)
    except UnreachableError:
        return False
    travel = np.rad2deg(np.abs(np.diff(q, axis=0)).sum(axis=0))
    return bool(np.all(travel >= MIN_JOINT_TRAVEL_DEG))


def random_joint_path(seed: int, index: int, robot: Robot) -> SplinePath:
    """Path i of seed S for a serial arm: 3-6 waypoints uniform inside its joint limits shrunk by
    JOINT_MARGIN of each range, from `default_rng([S, i])` like the DELTA corpus."""
    rng = np.random.default_rng([seed, index])
    span = robot.q_hi - robot.q_lo
    lo, hi = robot.q_lo + JOINT_MARGIN * span, robot.q_hi - JOINT_MARGIN * span
    for _ in range(MAX_TRIES):
        k = int(rng.integers(3, 7))
        pts = lo + rng.random((k, robot.n_joints)) * (hi - lo)
        path = SplinePath(f"rand-{robot.name}-{seed}-{index:04d}", pts, space="joint")
        if joint_path_ok(path, robot):
            return path
    raise RuntimeError(f"no admissible random {robot.name} path for seed {seed}, index {index}")


def corpus_path(seed: int, index: int, robot: Robot) -> SplinePath:
    """Path i of seed S of the corpus for this robot: Cartesian for the DELTA, else joint space."""
    return random_path(seed, index, robot) if robot.space == "cartesian" else \
        random_joint_path(seed, index, robot)
