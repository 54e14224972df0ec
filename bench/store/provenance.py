"""What a run records about where it ran (meta.json): the commit, the lock, every locked package's
installed version, the machine; and the one reader of a run's side files (meta, references,
study)."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path

from bench import ROOT
from bench.store.table import warn
from paths.textfile import InputFileError, read_text

LOCK = ROOT / "requirements.lock"
SIMD_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl",
              "avx512_vnni", "amx_tile", "asimd", "sve")  # what BLAS and the solvers dispatch on


def locked_packages(lock: Path = LOCK) -> list[str]:
    """The distribution names the lock pins (`name==version` lines), in its order."""
    try:
        text = lock.read_text()
    except OSError:
        return []
    names = [m.group(1) for m in re.finditer(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==", text, re.M)]
    return list(dict.fromkeys(names))  # a universal lock pins some twice, per Python version


def versions(lock: Path = LOCK) -> dict:
    """Python's version and the installed version of every locked distribution (None: absent)."""
    out = {"python": platform.python_version()}
    for pkg in locked_packages(lock):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def lock_hash(lock: Path = LOCK) -> str | None:
    """sha256 of the lock file the environment was installed from (None outside a checkout)."""
    return hashlib.sha256(lock.read_bytes()).hexdigest() if lock.exists() else None


def machine() -> dict:
    cpu, flags = "", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = (x.strip() for x in line.partition(":"))
            if key == "model name" and not cpu:
                cpu = value
            elif key in ("flags", "Features") and not flags:
                flags = set(value.split())
    except OSError:
        pass
    return {"cpu": cpu or platform.processor(), "cores": os.cpu_count(), "system": platform.platform(),
            "simd": [f for f in SIMD_FLAGS if f in flags]}


def read_json(file: Path, kind: type, unreadable: str | None = None):
    """A run's side file (meta.json, references.json, study.json) as a `kind` (dict or list), or
    None when it does not exist.  One that cannot be read, or holds another kind, is a warning
    ending in `unreadable` (what happens instead) and None; without `unreadable`, a ValueError
    naming the file (the caller cannot go on without it)."""
    file = Path(file)
    if not file.exists():
        return None
    try:
        value = json.loads(read_text(file))
        if not isinstance(value, kind):
            raise ValueError(f"not a JSON {'object' if kind is dict else 'list'}")
        return value
    except (InputFileError, ValueError) as e:
        if unreadable is None:
            raise ValueError(f"{file}: unreadable ({e})") from None
        warn(f"{file}: unreadable ({e}); {unreadable}")
        return None
