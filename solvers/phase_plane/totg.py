"""placeholder while bobrow is developed"""
from solvers.base import Solver
class Totg(Solver):
    name = "totg"
    def _solve(self, problem, dyn, grid):
        raise NotImplementedError
