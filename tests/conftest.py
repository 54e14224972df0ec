import numpy as np
import pytest

from bench.problem import Problem
from paths import get_fixture
from robots import Delta


@pytest.fixture(scope="session")
def robot():
    return Delta()


@pytest.fixture(scope="session")
def problems(robot):
    """Time-optimal problems on every fixture, built once."""
    return {name: Problem.make(robot, get_fixture(name)) for name in ("line", "arch", "spring",
                                                                       "adept")}


@pytest.fixture
def rng():
    return np.random.default_rng(1234)

