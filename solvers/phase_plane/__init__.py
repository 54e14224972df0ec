"""The phase-plane family: reachability analysis (toppra, copp-ra) and numerical integration."""
