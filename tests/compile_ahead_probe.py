"""Runs a solving script in a child process after the compile-ahead run
(bench.sweep.compiled.compile_all, which the forkserver's preload starts) and says which numba
kernel signatures the script compiled on top of it.  numba keeps one machine-code version per
argument-type signature in each kernel's `signatures`; a row that met a new one would pay numba's
compile (seconds) inside its own timing and time limit.  A child, because this process has
compiled other signatures already.  Shared by the tests of every family with compiled kernels."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import importlib, json, numba
from bench.sweep.compiled import compile_all
modules = [importlib.import_module(name) for name in {modules!r}]
kernels = {{f"{{m.__name__}}.{{k}}": v for m in modules for k, v in vars(m).items()
           if isinstance(v, numba.core.registry.CPUDispatcher)}}
compile_all()
before = {{k: set(v.signatures) for k, v in kernels.items()}}
solved, counts = 0, {{}}
{body}
new = {{k: sorted(map(str, set(v.signatures) - before[k])) for k, v in kernels.items()}}
print(json.dumps({{"kernels": len(kernels), "entries": sum(map(bool, before.values())),
                  "solved": solved, "counts": counts, "new": {{k: v for k, v in new.items() if v}}}}))
"""


def signatures_after_compile_all(modules, body):
    """`body` (Python source, top level) solves problems and counts its optimal answers in
    `solved` (and anything else it counts in the dict `counts`).  Returns kernels (in `modules`),
    entries (kernels compile_all gave a signature: a kernel called only by kernels is linked into
    its callers), solved, counts, and new: the signatures that `body` compiled, by kernel."""
    run = subprocess.run([sys.executable, "-c", CHILD.format(modules=list(modules), body=body)],
                         cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)},
                         timeout=900)  # a hang guard only
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])
