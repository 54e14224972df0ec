"""The trajbench command line: list, solve, run, report, compare, baseline, criterion.

Every error a user can cause ends in exit 2 and one line `trajbench: error: ...` naming the file,
line, option or key; Ctrl-C exits 130 with every row written so far whole.
"""

from __future__ import annotations

import argparse
import sys

from paths import PathError


def main(argv=None) -> int:
    from bench.cli import solve, sweep

    p = argparse.ArgumentParser(prog="trajbench", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    solve.add_commands(sub)
    sweep.add_commands(sub)
    args = p.parse_args(argv)
    if args.cmd == "solve" and args.repeat < 1:
        p.error("--repeat must be at least 1")
    commands = {"list": solve.cmd_list, "solve": solve.cmd_solve, **sweep.COMMANDS}
    try:
        return commands[args.cmd](args)
    except (PathError, ValueError) as e:
        print(f"trajbench: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # every row written so far is whole; --resume continues the run
        print("trajbench: interrupted; the rows finished so far are kept", file=sys.stderr)
        return 130
