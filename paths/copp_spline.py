"""copp's published random-spline benchmark (copp `tests/test_random_spline.rs`), rebuilt exactly.

Instance i of seed S: `rng = numpy.random.default_rng([S, i])`; 50 waypoints uniform in
[-0.5, 0.5]^7, then in this order vmax, vmin, amax, amin per joint; the path is the quintic
interpolating spline through the waypoints at uniform s in [0, 1] with zero velocity and
acceleration at both ends (copp_py.Path.from_waypoints' default; scipy's make_interp_spline(k=5)
with those end conditions is the same path to 1e-10), sampled at 1001 stations.  Kinematics only:
joint velocity and acceleration limits, no dynamics.

`copp-spline3` is the same instance with jerk limits drawn next from the same generator, as copp's
third-order benchmark states them: jmax = 50 U(0.9, 1.1) and jmin = -50 U(0.9, 1.1) per joint.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import make_interp_spline

from paths.base import GeometricPath, spline_pieces

NAME = "copp-spline"
NAME3 = "copp-spline3"  # with jerk limits
WAYPOINTS, JOINTS = 50, 7
STATIONS = 1001  # the suite's grid: 1000 segments
# copp's README, as published (Intel Ultra 9 285K, 100 instances of copp's own generator)
PUBLISHED = [
    {"solver": "copp-ra", "as": "TOPP2-RA", "time_ms": 0.665, "time_ms_std": 0.279,
     "tf_mean": 40.9034, "tf_std": 1.3787},
    {"solver": "copp-socp", "as": "COPP2-SOCP", "time_ms": 161.5, "time_ms_std": None,
     "tf_mean": 40.9000, "tf_std": None},
]
# the same README's third-order rows (jerk 50 +-10 %, two linearisation passes in its examples)
PUBLISHED3 = [
    {"solver": "copp-topp3-lp", "as": "TOPP3-LP", "time_ms": 346.4, "time_ms_std": None,
     "tf_mean": 41.4229, "tf_std": None},
    {"solver": "copp-topp3-socp", "as": "TOPP3-SOCP", "time_ms": 312.1, "time_ms_std": None,
     "tf_mean": 41.4186, "tf_std": None},
    {"solver": "copp-copp3-socp", "as": "COPP3-SOCP", "time_ms": 305.9, "time_ms_std": None,
     "tf_mean": 41.4186, "tf_std": None},
]


class QuinticPath(GeometricPath):
    """The quintic interpolating spline through joint-space waypoints at uniform s in [0, 1],
    at rest (zero q' and q'') at both ends."""

    space = "joint"
    c3 = True  # a quintic spline is C4

    def __init__(self, name: str, waypoints: np.ndarray):
        self.name, self.points = name, np.asarray(waypoints, float)
        u = np.linspace(0.0, 1.0, len(self.points))
        z = np.zeros(self.points.shape[1])
        self._sp = make_interp_spline(u, self.points, k=5, bc_type=([(1, z), (2, z)], [(1, z), (2, z)]))

    def evaluate(self, s):
        s = np.clip(np.asarray(s, float), 0, 1)
        return self._sp(s), self._sp(s, 1), self._sp(s, 2)

    def pieces(self):
        return spline_pieces(self._sp)

    def third(self, s):
        return self._sp(np.clip(np.asarray(s, float), 0, 1), 3)


def instance(seed: int, index: int, jerk: bool = False) -> tuple[QuinticPath, dict]:
    """(path, limits) of instance `index` of seed `seed`; limits as Problem.make keywords; with
    `jerk`, the copp-spline3 instance (the same path and limits, plus jerk limits)."""
    rng = np.random.default_rng([seed, index])
    W = rng.uniform(-0.5, 0.5, (WAYPOINTS, JOINTS))
    vmax = rng.uniform(0.9, 1.1, JOINTS)
    vmin = -rng.uniform(0.9, 1.1, JOINTS)
    amax = 5 * rng.uniform(0.9, 1.1, JOINTS)
    amin = -5 * rng.uniform(0.9, 1.1, JOINTS)
    limits = {"vmax": vmax, "vmin": vmin, "amax": amax, "amin": amin}
    if jerk:
        limits["jmax"] = 50 * rng.uniform(0.9, 1.1, JOINTS)
        limits["jmin"] = -50 * rng.uniform(0.9, 1.1, JOINTS)
    return QuinticPath(fixture_name(seed, index, jerk), W), limits


def fixture_name(seed: int, index: int, jerk: bool = False) -> str:
    return f"{NAME3 if jerk else NAME}:{seed}:{index}"


def parse_fixture(name: str) -> tuple[int, int] | None:
    """(seed, index) of a copp-spline instance's fixture name, None for any other name (a
    copp-spline3 name included: `parse_fixture3`)."""
    return _parse(name, NAME)


def parse_fixture3(name: str) -> tuple[int, int] | None:
    """(seed, index) of a copp-spline3 instance's fixture name, None for any other name."""
    return _parse(name, NAME3)


def _parse(name: str, suite: str) -> tuple[int, int] | None:
    parts = name.split(":")
    if len(parts) == 3 and parts[0] == suite and all(p.lstrip("-").isdigit() for p in parts[1:]):
        return int(parts[1]), int(parts[2])
    return None
