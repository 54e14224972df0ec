"""The dynamic programmes: Singh & Leu's and its two variants, Shin & McKay's and the iterative DP,
all on one Bellman sweep with its numba kernels (core.py)."""
