"""A geometric path: s in [0, 1] -> plate position (m), with exact first and second derivatives."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Path(ABC):
    name: str = "path"
    # "cartesian": p(s) is the plate position (N, 3), through the robot's inverse kinematics;
    # "joint": p(s) is q(s) itself (N, n), for a robot that takes joint-space paths
    space: str = "cartesian"
    # interior s values where p'' jumps (C1 joins); solvers put grid nodes there
    breakpoints: tuple[float, ...] = ()

    @abstractmethod
    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p(s), p'(s), p''(s), each (N, 3) -- or (N, n) in joint space -- for s (N,) in [0, 1]."""

    def __call__(self, s) -> np.ndarray:
        return self.evaluate(np.atleast_1d(np.asarray(s, float)))[0]

    def length(self, n: int = 4001) -> float:
        s = np.linspace(0, 1, n)
        return float(np.linalg.norm(np.diff(self(s), axis=0), axis=1).sum())

    def fingerprint(self, n: int = 257) -> bytes:
        """Bytes that change when the geometry changes (cache keys)."""
        p, dp, ddp = self.evaluate(np.linspace(0, 1, n))
        return np.round(np.concatenate([p, dp, ddp]), 12).tobytes()


class FunctionPath(Path):
    """A path given by three vectorised callables p, p', p''."""

    def __init__(self, name, p, dp, ddp):
        self.name, self._f = name, (p, dp, ddp)

    def evaluate(self, s):
        s = np.asarray(s, float)
        return tuple(np.broadcast_to(f(s), (len(s), 3)).astype(float) for f in self._f)
