"""Third order: jerk-limited profiles (rows.py: the jerk rows; our SOCP and copp's three solvers)."""
