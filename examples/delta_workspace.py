"""The DELTA's usable workspace for a user path (docs/constraints.md#the-deltas-workspace): the
points the inverse kinematics reaches and `--path-csv` accepts without --allow-near-singular, i.e.
both singularity measures above their floors (Delta.MIN_DET_D, Delta.MIN_DET_S).

`python examples/delta_workspace.py [PNG]` prints, per height z, the radius of the largest disc about
the z axis that is usable at every azimuth, the cylinder the docs state, and draws the figure.
"""

from __future__ import annotations

import sys

import numpy as np

from robots import get_robot
from robots.base import UnreachableError

Z = np.round(np.arange(-0.600, -0.1999, 0.005), 3)
# the arms sit at azimuths 0, 120 and 240 degrees, each plane a mirror: 0-60 degrees cover a turn
AZIMUTHS = np.deg2rad(np.arange(0.0, 60.01, 2.0))
RADII = np.round(np.arange(0.0, 0.4501, 0.005), 3)


def usable(points: np.ndarray, robot=None) -> np.ndarray:
    """Per point (N, 3), True when reachable and a margin away from both singularities."""
    robot = robot or get_robot("delta")
    reach = np.zeros(len(points), bool)
    for i, p in enumerate(points):
        try:
            robot.inverse_kinematics(p[None])
            reach[i] = True
        except UnreachableError:
            pass
    ok = reach.copy()
    if reach.any():
        for values, floor in robot.singularity_margins(points[reach]).values():
            ok[reach] &= values >= floor
    return ok


def disc_radius(z: float, robot=None) -> float:
    """The largest r in RADII with every point of radius <= r at height z usable, at every
    azimuth (0 when the axis itself is not usable)."""
    best = np.inf
    for a in AZIMUTHS:
        pts = np.stack([RADII * np.cos(a), RADII * np.sin(a), np.full_like(RADII, z)], 1)
        ok = usable(pts, robot)
        first_bad = np.argmin(ok) if not ok.all() else len(RADII)
        best = min(best, RADII[first_bad - 1] if first_bad > 0 else -1.0)
    return max(float(best), 0.0)


def cylinder(radii: np.ndarray, r: float) -> tuple[float, float]:
    """The longest run of heights whose disc radius is at least r: (z_low, z_high)."""
    good = radii >= r
    best, start = (0, -1), None
    for i, g in enumerate(list(good) + [False]):
        if g and start is None:
            start = i
        if not g and start is not None:
            if i - start > best[1] - best[0] + 1:
                best = (start, i - 1)
            start = None
    return float(Z[best[0]]), float(Z[best[1]])


def main(png: str | None) -> None:
    robot = get_robot("delta")
    radii = np.array([disc_radius(z, robot) for z in Z])
    for z, r in zip(Z, radii, strict=True):
        print(f"z = {z:+.3f} m   disc radius {r:.4f} m")
    for r in (0.10, 0.15):
        lo, hi = cylinder(radii, r)
        print(f"radius {r:.2f} m: z from {lo:+.3f} to {hi:+.3f} m")
    if png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.5))
        ax.fill_betweenx(Z, 0, radii, color="#9ecae1", label="usable at every azimuth")
        for r, style in ((0.10, "--"), (0.15, ":")):
            lo, hi = cylinder(radii, r)
            ax.plot([0, r, r, 0], [lo, lo, hi, hi], style, color="k",
                    label=f"r = {r:.2f} m, z in [{lo:.3f}, {hi:.3f}] m")
        ax.set_xlabel("radius from the base axis (m)")
        ax.set_ylabel("z (m, base at 0)")
        ax.set_title("DELTA: where a --path-csv point is accepted")
        ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        fig.savefig(png, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
