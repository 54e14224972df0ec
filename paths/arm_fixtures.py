"""Named joint-space fixtures for the serial arms: rest-to-rest natural cubic splines through
waypoints (rad) inside each arm's joint limits, chord-length parametrised like a user's joint-space
CSV path; and a `-jerk` variant for jerk limits, the quintic spline through the same waypoints.

A cubic spline is only C2 (its third derivative jumps at every knot), so a jerk limit is refused
on it; the quintic (`paths.copp_spline.QuinticPath`: C4, at rest with q' = q'' = 0 at both ends,
waypoints at uniform s) is the same reach with a third derivative that exists everywhere."""

from __future__ import annotations

import numpy as np

from paths.copp_spline import QuinticPath
from paths.csv_path import SplinePath

WAYPOINTS = {
    # a reach across the table: shoulder pan 1.6 rad, elbow and wrists folding and unfolding
    "ur5-reach": ("ur5", [[0.0, -1.2, 1.0, -1.4, -1.57, 0.0],
                          [0.6, -1.0, 0.8, -1.2, -1.3, 0.4],
                          [1.2, -0.8, 0.4, -1.0, -1.0, 0.8],
                          [1.6, -1.1, 0.9, -1.3, -1.5, 1.2]]),
    # the same kind of reach inside the Panda's tighter limits (q4 < -0.07, q6 > -0.02)
    "panda-reach": ("panda", [[0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8],
                              [0.5, -0.3, 0.3, -1.9, 0.3, 1.9, 1.0],
                              [1.0, 0.0, 0.5, -1.6, 0.5, 2.1, 1.3],
                              [1.4, -0.4, 0.2, -2.0, 0.2, 1.7, 1.6]]),
}
# the C3 variant -> the fixture whose waypoints it takes.  Named for its shape, not for jerk: it
# carries no jerk limit of its own (the problem's jmax, e.g. --jmax or a config's [limits], does)
JERK = {"ur5-reach-quintic": "ur5-reach"}
RENAMED = {"ur5-reach-jerk": "ur5-reach-quintic"}  # old name -> new, refused with the new one


def arm_fixture(name: str) -> SplinePath | QuinticPath:
    if name in JERK:
        return QuinticPath(name, np.array(WAYPOINTS[JERK[name]][1], float))
    return SplinePath(name, np.array(WAYPOINTS[name][1], float), space="joint")


ARM_FIXTURES = {name: (lambda n=name: arm_fixture(n)) for name in [*WAYPOINTS, *JERK]}
ARM_FIXTURE_ROBOT = {name: robot for name, (robot, _) in WAYPOINTS.items()}
ARM_FIXTURE_ROBOT.update({name: ARM_FIXTURE_ROBOT[base] for name, base in JERK.items()})
