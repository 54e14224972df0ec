"""What a solver library prints while it solves (casadi's "nlp_f failed: NaN detected", IPOPT's
banner, a Python warning), taken from the process's own stdout and stderr file descriptors -- C
libraries write there directly, past sys.stdout -- so it lands in the row's message, not in the
middle of a run's progress lines."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import warnings

MAX_CHARS = 400  # of the message: what a table cell and a log line can hold


class Captured:
    text = ""

    def summary(self) -> str:
        """The lines in one line, each once with its count: `nlp_f failed: NaN detected (x12)`."""
        counts: dict[str, int] = {}
        for line in self.text.splitlines():
            line = " ".join(line.split())
            if line:
                counts[line] = counts.get(line, 0) + 1
        out = "; ".join(k if n == 1 else f"{k} (x{n})" for k, n in counts.items())
        return out if len(out) <= MAX_CHARS else out[:MAX_CHARS - 3] + "..."


@contextlib.contextmanager
def library_output():
    """File descriptors 1 and 2 go to one temporary file for the block; `.text` holds it after."""
    got = Captured()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as tmp, warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("default")  # each distinct warning once, as Python shows them
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield got
        finally:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(AttributeError, ValueError, OSError):
                    stream.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            got.text = tmp.read().decode("utf-8", "replace") + "".join(
                f"{w.category.__name__}: {w.message}\n" for w in warned)
