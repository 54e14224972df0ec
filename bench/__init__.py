"""trajbench's benchmark side: judge, store, sweep, report, criterion, and the command line."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # the checkout: results/, reports/, the lock
