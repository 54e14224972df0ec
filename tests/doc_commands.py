"""The commands the README and docs/ show, as tests/test_documented_commands.py runs them
(the convention is in docs/testing.md#documented-commands).

A fenced block's info string says what the test does with it:

    ```sh runnable     every line is run, in order, on one fresh checkout copy (a fresh results/)
    ```sh long         the same, in the slow tier (a full run that takes minutes)
    ```sh norun        not run (it is the test suite itself, or needs a cluster); still checked
    ```sh synopsis     a usage summary ([--option ...]): its options are checked, nothing is run

Any other ```sh / ```bash block fails the test, so a new command has to choose.  A command's
trailing comment may say `(exit N)`: the exit status it must end with (else 0).  `trajbench` runs
as `python -m bench`, `.venv/bin/python` as this interpreter.

`python tests/doc_commands.py [FILE.md ...]` runs the runnable blocks (DOC_KINDS=runnable,long:
the long ones too) once on a fresh copy per file and prints each command's wall time: how the
tour's stated times are measured.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
KINDS = ("runnable", "long", "norun", "synopsis")
SHELLS = ("sh", "bash", "shell", "console")
_FENCE = re.compile(r"^(\s*)```(.*)$")
_EXIT = re.compile(r"\(exit (\d+)\)")


@dataclass
class Command:
    doc: Path
    line: int  # 1-based line of the command in its doc
    text: str  # the command without its trailing comment
    comment: str
    exit_code: int = 0

    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


@dataclass
class Block:
    doc: Path
    line: int
    lang: str
    kind: str | None  # one of KINDS, None when untagged
    commands: list[Command] = field(default_factory=list)


def _split_comment(text: str) -> tuple[str, str]:
    """`cmd  # comment` -> (cmd, comment); a '#' inside quotes or a word (a#b) is kept."""
    quote = None
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i].rstrip(), text[i + 1:].strip()
    return text.rstrip(), ""


def blocks(doc: Path) -> list[Block]:
    """Every fenced block of a markdown file, its shell commands joined over `\\` line ends."""
    out, cur, pending = [], None, None
    for n, raw in enumerate(doc.read_text().splitlines(), 1):
        m = _FENCE.match(raw)
        if m and cur is None:
            words = m.group(2).split()
            lang = words[0] if words else ""
            kind = next((w for w in words[1:] if w in KINDS), None)
            cur = Block(doc, n, lang, kind)
            continue
        if m:
            out.append(cur)
            cur = pending = None
            continue
        if cur is None or cur.lang not in SHELLS:
            continue
        cmd, comment = _split_comment(raw.strip())
        if pending is not None:  # a continued line
            pending.text = f"{pending.text[:-1].rstrip()} {cmd}"
            pending.comment = " ".join(x for x in (pending.comment, comment) if x)
        elif cmd:
            pending = Command(doc, n, cmd, comment)
            cur.commands.append(pending)
        if pending is not None:
            e = _EXIT.search(pending.comment)
            pending.exit_code = int(e.group(1)) if e else 0
            if not pending.text.endswith("\\"):
                pending = None
    return out


def all_blocks(docs=DOCS) -> list[Block]:
    return [b for d in docs for b in blocks(d)]


def fresh_checkout(tmp: Path) -> Path:
    """A copy of the checkout as a new user has it: bench/ copied (bench.ROOT is where bench/ is,
    so results/ and reports/ are the copy's own), the other packages and files linked, results/
    holding only its committed baselines, no reference cache."""
    root = tmp / "trajbench"
    root.mkdir()
    shutil.copytree(ROOT / "bench", root / "bench",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("solvers", "paths", "robots", "tests", "docs", "examples", "Makefile",
                 "pyproject.toml", "requirements.lock", "README.md"):
        if (ROOT / name).exists():
            (root / name).symlink_to(ROOT / name)
    _venv_view(Path(sys.prefix), root / ".venv")
    (root / "results").mkdir()
    (root / "reports").mkdir()
    for f in (ROOT / "results").glob("*baseline*.csv"):
        shutil.copy(f, root / "results" / f.name)
    return root


def _venv_view(venv: Path, view: Path) -> None:
    """A venv of the copy's own that uses this one's packages (its lib/ linked) with an install
    stamp newer than the lock, so a documented `make bench` runs the sweep and never reinstalls:
    a reinstall would point the shared venv's editable install at the copy."""
    (view / "bin").mkdir(parents=True)
    shutil.copy(venv / "pyvenv.cfg", view / "pyvenv.cfg")
    for d in ("lib", "lib64", "include"):
        if (venv / d).exists():
            (view / d).symlink_to((venv / d).resolve())
    name = f"python{sys.version_info.major}.{sys.version_info.minor}"
    for exe in ("python", "python3", name):
        (view / "bin" / exe).symlink_to(Path(sys.executable).resolve())
    (view / ".installed").touch()


def shell_line(cmd: str) -> str:
    """The command as bash runs it in the copy: `trajbench` is `python -m bench`."""
    py = sys.executable
    text = re.sub(r"(^|[\s;|&(])(\.venv/bin/trajbench|trajbench)(?=\s|$)", rf"\1{py} -m bench",
                  cmd)
    return re.sub(r"(^|[\s;|&(=])\.venv/bin/python(?=\s|$)", rf"\1{py}", text)


def run(cmd: Command, root: Path, timeout: float) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root)}
    env.pop("MAKEFLAGS", None)
    return subprocess.run(["bash", "-c", shell_line(cmd.text)], cwd=root, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _time_all(docs: list[Path]) -> int:
    import tempfile

    kinds = os.environ.get("DOC_KINDS", "runnable").split(",")
    for doc in docs:  # as the test runs them: one fresh copy per doc, its blocks in order
        with tempfile.TemporaryDirectory() as tmp:
            root = fresh_checkout(Path(tmp))
            for c in (c for b in blocks(doc) if b.kind in kinds for c in b.commands):
                t0 = time.perf_counter()
                p = run(c, root, timeout=3600)
                dt = time.perf_counter() - t0
                print(f"{dt:8.1f} s  exit {p.returncode} (want {c.exit_code})  {c.where()}  "
                      f"{c.text}", flush=True)
                if p.returncode != c.exit_code:
                    print(p.stderr[-2000:], flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_time_all([Path(a).resolve() for a in sys.argv[1:]] or DOCS))
