"""The README's solver table, made from the registry (solvers/__init__.py): each solver's family,
description, limits, objective and whether it takes boundary path speeds, as its `Supports` say
-- the same facts `trajbench list` prints.  tests/test_readme.py fails when the README's table is
not this one; `python tests/solver_table.py --write` rewrites it (after adding a solver)."""

from __future__ import annotations

import sys
from pathlib import Path

from solvers import REGISTRY

README = Path(__file__).resolve().parent.parent / "README.md"
BEGIN = "<!-- solver table: made by tests/solver_table.py from the registry; do not edit by hand -->"
END = "<!-- end of the solver table -->"


def row(name: str, cls) -> str:
    s = cls.supports
    limits = ", ".join(sym for sym, on in (("τ", s.torque_limits), ("v", s.velocity_limits),
                                           ("a", s.accel_limits), ("j", s.jerk_limits)) if on)
    objective = ("J(κ)" if s.mixed_cost else "time") + (", deadline" if s.final_time else "")
    ends = "yes" if s.boundary_speeds else "no"
    return f"| `{name}` | {cls.family} | {cls.description} | {limits} | {objective} | {ends} |"


def table() -> str:
    head = ["| name | family | what it is | limits | objective | boundary speeds |",
            "|---|---|---|---|---|---|"]
    return "\n".join([BEGIN, *head, *(row(n, c) for n, c in REGISTRY.items()), END])


def in_readme(text: str) -> str | None:
    """The README's table, markers included (None when the markers are missing)."""
    if BEGIN not in text or END not in text:
        return None
    return text[text.index(BEGIN):text.index(END) + len(END)]


if __name__ == "__main__":
    text = README.read_text()
    old = in_readme(text)
    if old is None:
        sys.exit(f"{README}: no solver table markers")
    if "--write" in sys.argv:
        README.write_text(text.replace(old, table()))
    else:
        print(table())
