"""The solvers whose optional backend this machine lacks (the Makefile's OPTIONAL: drake, ruckig),
by name, with the reason `trajbench list` gives."""

from solvers import REGISTRY

MISSING = {name: why for name, cls in REGISTRY.items() if (why := cls.unavailable()) is not None}
