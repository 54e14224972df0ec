"""Child processes die with their parent: a row child left behind by `kill -9` of the runner would
go on computing (adopted by PID 1) and hold gigabytes.

Linux's prctl(PR_SET_PDEATHSIG) makes the kernel send SIGKILL when the parent dies.  The runner's
forkserver sets it at start-up (its parent is the runner) and every row child sets it again (its
parent is the forkserver), so killing the runner takes down the whole tree.  Elsewhere a no-op.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent() -> bool:
    """Ask for SIGKILL when the parent dies; exit now if it already has.  True when in force."""
    if not sys.platform.startswith("linux"):
        return False
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)
    return True
