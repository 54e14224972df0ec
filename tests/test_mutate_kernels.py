"""The kernel mutator of tests/mutate_kernels.py on small sources: it changes one token of a
decorated function at a time, leaves every undecorated function and the rest of the text alone, and
every mutant still parses."""

import ast
import difflib

import mutate_kernels as mk

SOURCE = '''import numba
import numpy as np

TOL = 1e-9


@numba.njit(cache=True)
def kern(x, n):
    """A docstring 1 < 2."""
    s = 0.0
    for i in range(n):
        if x[i] < TOL and i != 0:
            continue
        s += max(x[i], 2 * s) - 1e-12
    return s


def plain(x, n):
    return x < n + 1


@njit
def down(n):
    for k in range(n - 1, -1, -1):
        if k >= 3 or k == 1:
            break
    return True
'''


def _changes():
    """Each mutant's name and its one changed line, old and new, from a plain text diff."""
    out = {}
    for m in mk.mutants(SOURCE):
        ast.parse(m.text)
        old, new = SOURCE.splitlines(), m.text.splitlines()
        diff = [d for d in difflib.unified_diff(old, new, lineterm="", n=0)
                if d[:1] in "+-" and d[:3] not in ("+++", "---")]
        assert len(diff) == 2, (m.name, diff)  # exactly one line changed, everything else identical
        assert (diff[0][1:], diff[1][1:]) == (m.old, m.new)
        assert old[m.line - 1] == m.old
        out[m.name] = m.new.strip()
    return out


def test_each_kind_of_mutant_in_the_kernels_and_none_elsewhere():
    """Columns counted by hand on SOURCE; nothing in plain(), the docstring, TOL's value or an
    index that is a name."""
    assert _changes() == {
        "kern:10:8:0.0to1.0": "s = 1.0",
        "kern:11:19:stop-1": "for i in range((n) - 1):",
        "kern:12:16:<to<=": "if x[i] <= TOL and i != 0:",
        "kern:12:22:andtoor": "if x[i] < TOL or i != 0:",
        "kern:12:28:!=to==": "if x[i] < TOL and i == 0:",
        "kern:12:31:0to1": "if x[i] < TOL and i != 1:",
        "kern:13:12:no-continue": "pass",
        "kern:14:10:+to-": "s -= max(x[i], 2 * s) - 1e-12",
        "kern:14:13:maxtomin": "s += min(x[i], 2 * s) - 1e-12",
        "kern:14:23:2to3": "s += max(x[i], 3 * s) - 1e-12",
        "kern:14:25:*to/": "s += max(x[i], 2 / s) - 1e-12",
        "kern:14:30:-to+": "s += max(x[i], 2 * s) + 1e-12",
        "kern:14:32:1e-12to1e-11": "s += max(x[i], 2 * s) - 1e-11",
        "down:24:19:start-1": "for k in range((n - 1) - 1, -1, -1):",
        "down:24:21:-to+": "for k in range(n + 1, -1, -1):",
        "down:24:23:1to0": "for k in range(n - 0, -1, -1):",
        "down:24:26:stop+1": "for k in range(n - 1, (-1) + 1, -1):",
        "down:24:27:1to0": "for k in range(n - 1, -0, -1):",
        "down:24:31:1to0": "for k in range(n - 1, -1, -0):",
        "down:25:13:>=to>": "if k > 3 or k == 1:",
        "down:25:16:3to4": "if k >= 4 or k == 1:",
        "down:25:18:ortoand": "if k >= 3 and k == 1:",
        "down:25:23:==to!=": "if k >= 3 or k != 1:",
        "down:25:26:1to0": "if k >= 3 or k == 0:",
        "down:26:12:no-break": "pass",
        "down:27:11:TruetoFalse": "return False",
    }


def test_the_numbers_are_source_order_and_the_sample_reads_their_last_digit():
    ms = list(mk.mutants(SOURCE))
    assert [m.number for m in ms] == list(range(1, len(ms) + 1))
    assert [m.line for m in ms] == sorted(m.line for m in ms)
    assert [m.number for m in mk.select(ms, "0", "")] == [10, 20]
    assert len(mk.select(ms, "0123456789", "")) == len(ms)


def test_columns_count_characters_after_non_ascii_text():
    src = '@numba.njit\ndef f(x):\n    y = "\u00e9\u00e9"; return x + 1\n'
    (plus, one) = mk.mutants(src)
    assert plus.new == '    y = "\u00e9\u00e9"; return x - 1'
    assert one.new == '    y = "\u00e9\u00e9"; return x + 0'
