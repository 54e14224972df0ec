"""The robustness suite's report: a case x solver table with one mark per row (correct, wrong
outcome, broke limits, failed, crashed, timed out, n/a), each solver's count of correct cases, the
cases with their expected outcomes and sources, and the same as a picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bench.judge.outcome import MARKS
from bench.report import html_page as H
from bench.report.common import plt, save
from bench.store.provenance import read_json
from bench.store.schema import read_rows
from bench.sweep.robustness import CASES
from solvers import REGISTRY

# one colour per mark, worst last; "not run": a case too big for that solver (the suite skips it)
COLOURS = {"correct": "#2e7d32", "unsupported": "#bdbdbd", "wrong outcome": "#ef6c00",
           "broke limits": "#fbc02d", "failed": "#8e24aa", "timed out": "#1565c0",
           "crashed": "#b71c1c", "not run": "#ffffff"}


CORRECT = ("A row is *correct* when its status is the expected one, its verified cost lies within "
           "the case's tolerance above the expected cost (never below a closed form), and an "
           "`optimal` answer needed no repair by the referee.")


def mark_table(df: pd.DataFrame) -> pd.DataFrame:
    """Cases (rows, the suite's order) x solvers (columns, the run's order): each row's mark,
    "not run" where the suite skips that pair."""
    cases = [c for c in CASES if c in set(df.case)]
    order = {name: i for i, name in enumerate(REGISTRY)}
    solvers = sorted(dict.fromkeys(df.solver), key=lambda s: order.get(s, len(order)))
    marks = df.drop_duplicates(["case", "solver"], keep="last").set_index(["case", "solver"])
    return pd.DataFrame([[marks.outcome.get((c, s), "not run") or "not run" for s in solvers]
                         for c in cases], index=cases, columns=solvers)


def correct_counts(df: pd.DataFrame) -> dict[str, tuple[int, int]]:
    """{solver: (cases correct, cases run)}."""
    return {s: (int(g.correct.fillna(False).astype(bool).sum()), len(g))
            for s, g in df.groupby("solver", sort=False)}


def write_robustness_report(df: pd.DataFrame, out: Path, title: str,
                            html_header: tuple[dict, Path] | None = None) -> Path:
    table, counts = mark_table(df), correct_counts(df)
    meta = html_header[0] if html_header else {}
    m = meta.get("machine") if isinstance(meta.get("machine"), dict) else {}
    md = [f"# trajbench robustness report: {title}", "",
          f"Machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores; commit "
          f"`{str(meta.get('git_commit') or '?')[:10]}`; {meta.get('start', '?')} to "
          f"{meta.get('end', '?')}.", "",
          CORRECT + "  Marks: "
          + ", ".join(f"`{v}` {k}" for k, v in MARKS.items()) + ", `-` not run (too big for that "
          "solver).", "",
          "| case | " + " | ".join(table.columns) + " |", "|---|" + "---|" * len(table.columns)]
    for case, row in table.iterrows():
        md.append(f"| {case} | " + " | ".join(MARKS.get(v, "-") for v in row) + " |")
    md.append("| **correct** | " + " | ".join(f"**{counts[s][0]}/{counts[s][1]}**"
                                              for s in table.columns) + " |")
    md += ["", "![case x solver](robustness.png)", "", "## Cases", "",
           "| case | stresses | expected | stations | source |", "|---|---|---|---|---|"]
    expected = df.drop_duplicates("case").set_index("case").expected
    for case in table.index:
        c = CASES[case]
        md.append(f"| {case} | {c.what} | {expected.get(case, '')} | {c.grid or 'solver grid'} | "
                  f"{c.source} |")
    md += ["", "## Rows that are not correct", ""]
    bad = df[~df.correct.fillna(False).astype(bool)]
    for r in bad.itertuples():
        gap = "" if pd.isna(r.gap) else f", gap {r.gap:+.3%}"
        rep = "" if pd.isna(r.repair_scale) or r.repair_scale >= 1 else \
            f", repair {r.repair_scale:.6f}"
        msg = "" if pd.isna(r.message) else " ".join(str(r.message).split())[:160]
        md.append(f"- {r.case} / {r.solver}: {r.outcome} ({r.status}{gap}{rep}) {msg}".rstrip())
    _plot(table, counts, out / "robustness.png")
    if html_header is not None:
        meta, results_dir = html_header
        _html(table, counts, df, out, title=title, meta=meta, results_dir=results_dir)
    f = out / "report.md"
    f.write_text("\n".join(md) + "\n")
    return f


def _plot(table: pd.DataFrame, counts: dict, file: Path) -> None:
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    names = list(COLOURS)
    codes = np.array([[names.index(v) if v in names else names.index("not run") for v in row]
                      for row in table.to_numpy()], dtype=float)
    fig, ax = plt.subplots(figsize=(3.5 + 0.6 * len(table.columns), 1.6 + 0.32 * len(table)))
    ax.imshow(codes, cmap=ListedColormap(list(COLOURS.values())), vmin=-0.5,
              vmax=len(names) - 0.5, aspect="auto")
    ax.set_xticks(range(len(table.columns)),
                  [f"{s}\n{counts[s][0]}/{counts[s][1]}" for s in table.columns], rotation=60,
                  ha="right", fontsize=7)
    ax.set_yticks(range(len(table)), table.index, fontsize=7)
    ax.set_xticks(np.arange(-0.5, len(table.columns)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(table)), minor=True)
    ax.grid(which="minor", color="#999", linewidth=0.5)
    ax.tick_params(which="minor", length=0)
    ax.legend(handles=[Patch(facecolor=c, edgecolor="#999", label=k) for k, c in COLOURS.items()],
              fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1))
    ax.set_title("robustness: one mark per case and solver", fontsize=9)
    save(fig, file)


def _ink(colour: str) -> str:
    """Black or white text, whichever reads on the background `colour` ("#rrggbb")."""
    r, g, b = (int(colour[i:i + 2], 16) for i in (1, 3, 5))
    return "#000" if 0.299 * r + 0.587 * g + 0.114 * b > 150 else "#fff"


def _html(table, counts, df, out: Path, *, title: str, meta: dict, results_dir: Path) -> None:

    page = H.Page(f"trajbench robustness report: {title}")
    H.header(page, meta, out, results_dir)
    cell = {k: f'<td style="background:{c};color:{_ink(c)};text-align:center" title="{H.esc(k)}">'
               f'{H.esc(MARKS.get(k, "-"))}</td>' for k, c in COLOURS.items()}
    head = "".join(f"<th>{H.esc(s)}</th>" for s in table.columns)
    body = [f"<tr><td class=l>{H.esc(case)}</td>" + "".join(cell.get(v, cell["not run"])
                                                            for v in row) + "</tr>"
            for case, row in table.iterrows()]
    body.append("<tr><td class=l><b>correct</b></td>" + "".join(
        f"<td><b>{counts[s][0]}/{counts[s][1]}</b></td>" for s in table.columns) + "</tr>")
    page.h(2, "Case x solver")
    page.p(CORRECT.replace("*", "").replace("`", "") + " Marks: " + ", ".join(
        f"{v}: {k}" for k, v in MARKS.items()) + "; -: not run (too big for that solver).", "note")
    page.add(f'<table><thead><tr><th class=l>case</th>{head}</tr></thead><tbody>'
             + "".join(body) + "</tbody></table>")
    page.h(2, "Every row")
    cols = ["case", "solver", "status", "outcome", "expected", "cost", "gap", "repair_scale",
            "compute_s", "message"]
    order = {c: i for i, c in enumerate(table.index)}
    rank = {s: i for i, s in enumerate(table.columns)}
    rows = df.assign(_c=df.case.map(order), _s=df.solver.map(rank)).sort_values(["_c", "_s"])
    page.add(H.df_table(rows[[c for c in cols if c in df.columns]], left=2))
    page.write(out / "report.html")


def latest_robustness(root: Path) -> tuple[dict[str, tuple[int, int]], str] | None:
    """The newest robustness run among the folders of `root` (the main report's results folder):
    ({solver: (cases correct, cases run)}, "run <name>, commit <c>"), or None when there is none."""
    runs = []
    for meta_file in Path(root).glob("*/meta.json"):
        try:
            meta = read_json(meta_file, dict)
        except ValueError:
            continue
        if isinstance(meta.get("config_meaning"), dict) and \
                meta["config_meaning"].get("suite") == "robustness" and meta.get("end"):
            runs.append((str(meta["end"]), meta_file.parent, meta))
    if not runs:
        return None
    end, run, meta = max(runs, key=lambda r: r[0])
    rows = [r for r in read_rows(run / "results.csv") if r.get("case")]
    if not rows:
        return None
    df = pd.DataFrame(rows)
    df["correct"] = df.correct.map(lambda v: str(v).lower() == "true")
    where = f"run {run.name}, commit {str(meta.get('git_commit') or '?')[:10]}, ended {end}"
    return correct_counts(df), where


def robustness_text(robust: tuple[dict, str] | None, results_dir: Path, solvers=None) -> str:
    """The main report's robustness line: each solver's correct cases in the newest suite run
    beside this one, or how to make one."""
    if robust is None:
        parent = Path(results_dir).parent
        return (f"Robustness: no robustness run beside this one (in {parent}/). Make one with "
                f"`trajbench run --suite robustness --out {parent}/robustness` (some minutes; "
                "`--cases` for a few), then `trajbench report` this run again: each solver's "
                "cases answered correctly appear here and as a column of the gap table.")
    counts, where = robust
    if solvers is None:
        return (f"Robustness: the cases of the robustness suite each solver answered correctly "
                f"(the gap table's last column), from {where}.")
    cells = [f"{s} {counts[s][0]}/{counts[s][1]}" if s in counts else f"{s} not run"
             for s in solvers]
    return f"Robustness (cases correct, {where}): " + ", ".join(cells) + "."
