"""The phase-plane family: reachability analysis (toppra, copp-ra) and numerical integration.
What another family may use of it is exported here: ra-certified's search for a profile's worst
point on a segment (the SOCPs' `certify` refines where it does)."""

from solvers.phase_plane.ra_refine import worst_points

__all__ = ["worst_points"]
