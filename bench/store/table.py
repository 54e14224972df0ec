"""Result tables that cannot be silently corrupted.

- `exclusive(dir)`: an `fcntl.flock` on `dir/.lock`, so two processes never append to one table.
- `read_table(file, table)`: every row is checked (all fields present, a known status, numbers that
  parse, no repeated key); a damaged row is left out with a warning naming its line, never carried
  into a report or counted as done.  A whole row that contradicts itself -- a key other than its
  fields give, a derived column (a gap, a robustness verdict) other than its own fields give, a
  value no writer can produce (a cost <= 0) -- is refused, whatever the caller: it was edited, and
  dropping it would hide the edit while recomputing it would launder it.
- `repair_table(file, table)`, on resume: the same, and the file is rewritten (atomically) with a
  valid header and only the valid rows, so the resumed run recomputes what was lost.
- `RowCheck`: those checks row by row, for any format (results.parquet goes through it too).
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import sys
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from paths.textfile import InputFileError, read_bytes
from solvers.problem import STATUSES

MAX_TABLE_BYTES = 1024**3  # a results table is read whole; 1 GB is some 2 million rows


class ResultsError(ValueError):
    """A results directory or table that cannot be used; the message names it."""


@contextmanager
def exclusive(out_dir: str | Path):
    """Hold an exclusive lock on `out_dir` (created if need be) for the duration."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    f = open(out_dir / ".lock", "a+")  # noqa: SIM115 -- held open for the lock's lifetime
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "unknown"
        f.close()
        raise ResultsError(f"{out_dir}: in use by another trajbench process (PID {holder}); "
                           "wait for it to finish or choose another --out") from None
    try:
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        yield
    finally:
        f.close()  # releases the lock; the file stays (unlinking it would race with a newcomer)


def writable_dir(path: str | Path, what: str, files=(), dirs=()) -> Path:
    """Refuse, before any work, an output directory that cannot be written: `path` (or the part
    of it that exists) not a directory, under a file, on a read-only or virtual file system
    (/proc), or holding a directory where one of `files` should be, or a non-directory where one
    of `dirs` should be.  Nothing is left behind: the probe file is removed at once."""
    if str(path).strip() == "":
        raise ResultsError(f"{what}: an empty path")
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ResultsError(f"{what} {path}: exists and is not a directory")
    existing = path
    while not existing.exists():  # the nearest ancestor that exists is where mkdir starts
        if existing.is_symlink():
            raise ResultsError(f"{what} {path}: {existing} is a dangling symbolic link")
        existing = existing.parent
    if not existing.is_dir():
        raise ResultsError(f"{what} {path}: {existing} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".trajbench-probe-", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise ResultsError(f"{what} {path}: cannot write in {existing} ({e.strerror})") from None
    for name in files:
        if (path / name).exists() and not (path / name).is_file():
            raise ResultsError(f"{what} {path}: {path / name} is not a regular file")
    for name in dirs:
        if (path / name).exists() and not (path / name).is_dir():
            raise ResultsError(f"{what} {path}: {path / name} is not a directory")
    return path


def writable_file(file: str | Path, what: str) -> Path:
    """The same for an output file: its folder writable, the file itself not a directory."""
    file = Path(file)
    if file.is_dir():
        raise ResultsError(f"{what} {file}: is a directory")
    if file.exists() and not file.is_file():
        raise ResultsError(f"{what} {file}: not a regular file")
    writable_dir(file.parent, f"{what} {file}: its folder")
    return file


@dataclass(frozen=True)
class Table:
    """A table's layout: its columns, how a row is keyed, and what makes a row invalid."""

    columns: list[str]
    key: Callable[[dict], str]
    check: Callable[[dict], str | None]  # why the row is damaged (dropped when reading around it)
    # why a whole row contradicts itself or physics (always refused), or None; called with the
    # row and the columns its file holds, it fills in the derived columns the file lacks
    contradiction: Callable[[dict, set], str | None] = lambda row, present: None


class RowCheck:
    """The checks each row of one table file passes, whatever its format: its own fields
    (`table.check`), a key that its fields give (a blank one is rebuilt, with a warning where the
    file has a key column), no contradiction (`table.contradiction`), no key seen before.  Damage
    goes to `note` (a warning, or with `strict` a ResultsError); a contradiction is a ResultsError
    naming the file, the place, the row and the column."""

    def __init__(self, file, table: Table, note: Callable[[str], None], dropped: str):
        self.file, self.table, self.note, self.dropped = file, table, note, dropped
        self.seen: dict[str, str] = {}

    def row(self, row: dict, where: str) -> tuple[dict | None, bool]:
        """(the row to keep with its key and derived columns filled in, or None; whether the file
        needs rewriting).  `row` holds the columns its file has."""
        present, has_key = set(row), "key" in row
        why = damage(row, self.table)
        if why is not None:
            self.note(f"{self.file}: {where}: {why}; {self.dropped}")
            return None, True
        row = {c: row.get(c, "") for c in self.table.columns}
        dirty = False
        if "key" in self.table.columns:
            k = self.table.key(row)
            if row["key"] == "":
                if has_key:  # a warning (with `strict` a refusal), as before
                    self.note(f"{self.file}: {where}: the key is blank; rebuilt from its fields "
                              f"as {k!r}")
                row["key"], dirty = k, True
            elif row["key"] != k:
                raise ResultsError(f"{self.file}: {where}: row {row['key']}: column key does not "
                                   f"match its fields, which give {k!r}")
        key = self.table.key(row)
        why = self.table.contradiction(row, present)
        if why is not None:
            raise ResultsError(f"{self.file}: {where}: row {key}: {why}")
        if key in self.seen:
            self.note(f"{self.file}: {where}: repeats the row of {self.seen[key]}; {self.dropped}")
            return None, True
        self.seen[key] = where
        return row, dirty


def warn(message: str) -> None:
    print(f"trajbench: warning: {message}", file=sys.stderr, flush=True)


def _parse(file: Path, table: Table, repair: bool, strict: bool = False
           ) -> tuple[list[dict], bool, list[str] | None]:
    """(valid rows, whether the file needs rewriting to hold exactly them, its header)."""
    try:
        data = read_bytes(file, MAX_TABLE_BYTES)
    except InputFileError as e:
        raise ResultsError(str(e)) from None
    dropped = "dropped, to be recomputed" if repair else "left out"
    fixed = "rewritten" if repair else "read by the expected columns"
    dirty = False

    def note(message):  # a problem: named on stderr, or with `strict` refused
        if strict:
            raise ResultsError(message)
        warn(message)

    if data and not data.endswith(b"\n"):  # a write cut off by a kill
        n_lines = data.count(b"\n") + 1
        note(f"{file}: line {n_lines}: cut off mid-write; {dropped}")
        data, dirty = data[: data.rfind(b"\n") + 1], True
    # undecodable bytes survive as surrogates, so the row holding them is named and dropped
    text = data.decode("utf-8", errors="surrogateescape").removeprefix("\ufeff")
    reader = csv.reader(io.StringIO(text, newline=""))
    header, rows, found = None, [], None
    check = RowCheck(file, table, note, dropped)
    start = 1
    while True:
        try:
            fields = next(reader)
        except StopIteration:
            break
        except csv.Error as e:  # a NUL byte, say: that record is lost, the reader goes on
            line, start = start, reader.line_num + 1
            if header is None:
                header = table.columns
            note(f"{file}: line {line}: not CSV ({e}); {dropped}")
            dirty = True
            continue
        line, start = start, reader.line_num + 1
        if header is None:
            if fields == table.columns:
                header = found = fields
                continue
            if len(fields) > 1 and len(set(fields)) == len(fields) and set(fields) <= set(table.columns):
                header, dirty = fields, True  # another layout of the same columns: read by it
                found = fields
                continue
            header, dirty = table.columns, True
            if _shape_problem(fields, header) or damage(dict(zip(header, fields, strict=False)),
                                                        table):
                note(f"{file}: line {line}: not a valid header; {fixed}")
                continue
            note(f"{file}: line {line}: the header is missing; {fixed}")
        why = _shape_problem(fields, header)
        if why is not None:
            note(f"{file}: line {line}: {why}; {dropped}")
            dirty = True
            continue
        row, changed = check.row(dict(zip(header, fields, strict=True)), f"line {line}")
        dirty |= changed
        if row is not None:
            rows.append(row)
    if header is None:  # empty file
        if strict:
            raise ResultsError(f"{file}: empty, not even a header")
        dirty = True
    return rows, dirty, found


def _shape_problem(fields: list[str], header: list[str]) -> str | None:
    """What makes a CSV record no row at all: empty, not UTF-8, the wrong number of fields."""
    if not fields or all(not f.strip() for f in fields):
        return "an empty row"
    if any("\udc80" <= ch <= "\udcff" for f in fields for ch in f):
        return "not UTF-8 text"
    if len(fields) != len(header):
        return f"{len(fields)} fields where the header has {len(header)}"
    return None


def damage(row: dict, table: Table) -> str | None:
    """Why a row's own fields are unusable (a column missing or unparseable), or None."""
    row = {c: "" for c in table.columns} | row
    try:
        return table.check(row)
    except ValueError as e:  # from need(): names the column
        return str(e)
    except (KeyError, TypeError) as e:
        return f"unreadable ({type(e).__name__}: {e})"


def read_table(file: str | Path, table: Table, strict: bool = False) -> list[dict]:
    """The valid rows of `file` ([] when it does not exist); bad rows are named and left out, or
    with `strict` the first problem is a ResultsError."""
    return read_table_with_header(file, table, strict)[0]


def read_table_with_header(file: str | Path, table: Table, strict: bool = False
                           ) -> tuple[list[dict], list[str] | None]:
    """(valid rows, the file's own header or None when it has none)."""
    file = Path(file)
    if not file.exists():
        return [], None
    rows, _, header = _parse(file, table, repair=False, strict=strict)
    return rows, header


def repair_table(file: str | Path, table: Table) -> list[dict]:
    """The valid rows of `file`, which is rewritten to hold exactly them under a valid header."""
    file = Path(file)
    if not file.exists():
        return []
    rows, dirty, _ = _parse(file, table, repair=True)
    if dirty:
        write_table(file, table, rows)
    return rows


def has_rows(file: str | Path) -> bool:
    """Whether a table holds a line past its header (valid or not: before a run decides what a
    folder holds, nothing in it is dropped)."""
    file = Path(file)
    if not file.is_file():
        return False
    with open(file, "rb") as f:
        lines = (line for line in f if line.strip())
        return next(lines, None) is not None and next(lines, None) is not None


def write_table(file: Path, table: Table, rows: list[dict]) -> None:
    """Replace `file` by header + rows, atomically: a crash leaves the old or the new file."""
    tmp = file.with_name(file.name + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=table.columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, file)
    fd = os.open(file.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# --- checks shared by the tables --------------------------------------------------------------
def need(row: dict, col: str, kind: type, optional: bool = False):
    """Parse row[col] as `kind` (int, float, bool, json); raise ValueError naming the column."""
    text = row.get(col, "")
    if text == "":
        if optional:
            return None
        raise ValueError(f"column {col} is empty")
    try:
        if kind is bool:
            if text not in ("True", "False"):
                raise ValueError
            return text == "True"
        if kind is json:
            return json.loads(text)
        return int(text) if kind is int else float(text)
    except ValueError:
        raise ValueError(f"column {col} = {text[:40]!r} is not {kind.__name__}") from None


def check_status(row: dict) -> str | None:
    if row.get("status") not in STATUSES:
        return f"status {row.get('status', '')!r} is not one of {', '.join(STATUSES)}"
    return None


def check_kappa(row: dict) -> str | None:
    k = need(row, "kappa", float)
    return None if 0 <= k <= 1 else f"kappa {k} is outside [0, 1]"



@contextmanager
def appender(file: Path, table: Table):
    """`add(rows)` appends rows to `file` (header first when the file is new), each call flushed
    and fsynced before it returns: a kill loses at most the rows being written, and the reader
    drops a line cut off mid-write."""
    file = Path(file)
    new = not file.exists()
    with open(file, "a", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=table.columns, extrasaction="ignore")
        if new:
            w.writeheader()
            f.flush()

        def add(rows: list[dict]) -> None:
            w.writerows(rows)
            f.flush()
            os.fsync(f.fileno())

        yield add
