"""The phase-plane family: reachability analysis (toppra, copp-ra) and numerical integration."""
from solvers.phase_plane.ra_certified import RaCertified as RaCertified  # idp's guide (solvers.dp.idp_guide)
