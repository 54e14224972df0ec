"""Read a user's text file without hanging, exhausting memory, or failing without naming it.

Only regular files are read (a FIFO or /dev/zero would block or never end), only up to MAX_BYTES,
and the text must be UTF-8; a leading byte-order mark (as Excel writes it) is dropped.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

MAX_BYTES = 50 * 1024 * 1024  # far above any path, config or results file this suite writes


class InputFileError(ValueError):
    """The message names the file (and the line, where there is one)."""


def read_bytes(filename: str | os.PathLike, max_bytes: int = MAX_BYTES) -> bytes:
    filename = Path(filename)
    try:
        st = os.stat(filename)
    except OSError as e:
        raise InputFileError(f"{filename}: cannot read ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputFileError(f"{filename}: not a regular file")
    if st.st_size > max_bytes:
        raise InputFileError(f"{filename}: {st.st_size / 2**20:.1f} MB, over the "
                             f"{max_bytes / 2**20:.0f} MB limit for this file")
    try:
        with open(filename, "rb") as f:
            data = f.read(max_bytes + 1)  # the file may have grown since the stat
    except OSError as e:
        raise InputFileError(f"{filename}: cannot read ({e.strerror})") from None
    if len(data) > max_bytes:
        raise InputFileError(f"{filename}: over the {max_bytes / 2**20:.0f} MB limit for this file")
    return data


def read_text(filename: str | os.PathLike, max_bytes: int = MAX_BYTES) -> str:
    data = read_bytes(filename, max_bytes)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise InputFileError(f"{filename}: line {line}: not UTF-8 text (byte 0x{data[e.start]:02x})"
                             ) from None
