"""Tasks for the executor tests that misbehave on purpose, in a module of their own: the test
deployment's workers import it (tests/ is on their path), without the test module's imports."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

HANG_S = 240  # longer than any test waits


def answer(key, marker=None):
    """key at once; with a marker directory, key 0 the first time blocks (for HANG_S) once it has
    left a file there naming its process, so the test can kill it mid-row."""
    if marker is not None and key == 0:
        f = Path(marker) / "started"
        if not f.exists():
            f.write_text(str(os.getpid()))
            time.sleep(HANG_S)
    return key


def hang_or_answer(key):
    if key == 0:
        threading.Event().wait()  # no one sets it: only the executor ends this task
    return key


def kill_own_worker_or_answer(key):
    if key == 0:
        time.sleep(0.5)  # a row that runs a while, then takes its worker down (a segfault)
        os.kill(os.getpid(), signal.SIGKILL)
    return key
