"""The trajbench command line: list, solve, run, report, compare, baseline, criterion.

Every error a user can cause ends in exit 2 and one line `trajbench: error: ...` naming the file,
line, option or key; Ctrl-C exits 130 with every row written so far whole.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys

from bench.cli import runs, solve
from paths import PathError

# a value that starts with a minus: -30, -1e-3, -30,-30,-30 (argparse would take it for an option)
_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)[\w.+\-,]*$", re.IGNORECASE)


def join_negative_values(argv: list[str]) -> list[str]:
    """`--tau-min -30,-30,-30` as `--tau-min=-30,-30,-30`: no option of trajbench starts with a
    digit, so a long option followed by a negative number (list) takes it as its value."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if (a.startswith("--") and "=" not in a and a != "--" and i + 1 < len(argv)
                and _NEGATIVE.match(argv[i + 1])):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _quiet_stdout() -> None:
    """After a closed pipe (`trajbench list | head -1`): further output goes nowhere, so the
    interpreter's final flush raises nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


def _os_error(e: OSError) -> str:
    where = f"{e.filename}: " if e.filename else ""
    return f"{where}{e.strerror or e}"


def parser() -> argparse.ArgumentParser:
    """The whole command line (also walked by the tests: every option has help text, every option
    a doc names exists)."""
    p = argparse.ArgumentParser(prog="trajbench", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    solve.add_commands(sub)
    runs.add_commands(sub)
    return p


def main(argv=None) -> int:

    # a file grown past `ulimit -f` is an OSError (EFBIG) with the file's name, not a kill
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    p = parser()
    args = p.parse_args(join_negative_values(list(sys.argv[1:] if argv is None else argv)))
    if args.cmd == "solve" and args.repeat < 1:
        p.error("--repeat must be at least 1")
    commands = {"list": solve.cmd_list, "solve": solve.cmd_solve, **runs.COMMANDS}
    try:
        code = commands[args.cmd](args)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return code
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as CLI tools do
        _quiet_stdout()
        return 141  # 128 + SIGPIPE, what a shell reports for a tool killed by the closed pipe
    except (PathError, ValueError) as e:
        print(f"trajbench: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a file that could not be written mid-run: disk full, ulimit -f, EIO
        print(f"trajbench: error: {_os_error(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # every row written so far is whole; --resume continues the run
        print("trajbench: interrupted; the rows finished so far are kept", file=sys.stderr)
        return 130
