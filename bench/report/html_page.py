"""report.html: the report a person browses, one self-contained file that works from file:// with
no network -- plotly.js is inlined once in the page's head, every figure is a div drawn by it, the
tables sort by a click on their header (a few lines of inline JS), and nothing is loaded from a URL.

A row's *flag* says how far to trust it: `ok` (optimal, feasible as given), `repaired` (optimal, but
the referee had to slow the profile down to meet a limit between nodes: its verified cost is the
repaired one), or the status itself (`inaccurate`, `infeasible`, `failed`, ...).  Plots draw `ok`
rows filled, `repaired` ones with a dot and a black rim, the rest hollow; tables colour the row."""

from __future__ import annotations

import html
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from bench.report.common import timing_note

CSS = """
body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1400px;color:#222}
h1{font-size:1.5em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}h3{margin-top:1.2em}
table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}
th,td{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#eee;cursor:pointer;user-select:none}th.sorted-asc:after{content:" \\25B2"}
th.sorted-desc:after{content:" \\25BC"}td.l,th.l{text-align:left}td:not(.l){white-space:nowrap}
tr.flag-repaired td{background:#fff3cd}tr.flag-inaccurate td{background:#fde2c8}
tr.flag-bad td{background:#f8d7da;color:#555}
.note{color:#555;font-size:0.9em}#page-errors{color:#b00;font-weight:bold}
.legend-flags span{padding:0 6px;margin-right:6px;border:1px solid #ccc}
"""

# Errors of the page's scripts are written into the page, where a reader (and the browser test)
# sees them; set before plotly.js so its own errors land there too.
ERRORS_JS = """
window.addEventListener('error',function(e){var d=document.getElementById('page-errors');
if(!d){d=document.createElement('div');d.id='page-errors';document.body.prepend(d);}
d.textContent+='script error: '+e.message+' ';});
"""

SORT_JS = """
document.querySelectorAll('table.sortable').forEach(function(t){
 t.querySelectorAll('th').forEach(function(th,i){th.addEventListener('click',function(){
  var asc=!th.classList.contains('sorted-asc');
  t.querySelectorAll('th').forEach(function(h){h.classList.remove('sorted-asc','sorted-desc');});
  th.classList.add(asc?'sorted-asc':'sorted-desc');
  var body=t.tBodies[0],rows=Array.from(body.rows);
  function key(r){var c=r.cells[i],v=c.getAttribute('data-v');
   if(v===null)v=c.textContent;var x=parseFloat(v);return isNaN(x)?v:x;}
  rows.sort(function(a,b){var x=key(a),y=key(b);
   if(typeof x!==typeof y){x=String(x);y=String(y);}
   return (x<y?-1:x>y?1:0)*(asc?1:-1);});
  rows.forEach(function(r){body.appendChild(r);});});});});
"""


def esc(x) -> str:
    return html.escape("" if x is None else str(x))


def num(x, spec: str = ".5f") -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) or x is pd.NA else format(x, spec)


def flags(df: pd.DataFrame) -> pd.Series:
    """`flag` of every row of `df` at once (the same rules, without a Python call per row)."""
    repaired = df.feasible.isin([False, "False"]) | (pd.to_numeric(df.repair_scale) < 1)
    ok = np.where(repaired.to_numpy(bool), "repaired", "ok")
    return pd.Series(np.where(df.status.ne("optimal").to_numpy(bool), df.status.astype(str), ok),
                     index=df.index, dtype=object)


def flag(r) -> str:
    """ok, repaired, or the status (see the module's docstring)."""
    if r.status != "optimal":
        return r.status
    repair = r.repair_scale
    if r.feasible is False or r.feasible == "False" or (pd.notna(repair) and repair < 1):
        return "repaired"
    return "ok"


def _row_class(f: str) -> str:
    return {"ok": "", "repaired": "flag-repaired", "inaccurate": "flag-inaccurate"}.get(f, "flag-bad")


def table(headers: list[str], rows: list[list], row_classes: list[str] | None = None,
          left: int | set = 1, sortable: bool = True) -> str:
    """An HTML table; a cell is text or (text, sort value, style).  The first `left` columns (or
    the columns in the set `left`) are left-aligned (names, messages), the rest are numbers."""
    left = set(range(left)) if isinstance(left, int) else left
    cls = ' class="sortable"' if sortable else ""
    out = [f"<table{cls}><thead><tr>"]
    out += [f'<th class="{"l" if i in left else ""}">{esc(h)}</th>' for i, h in enumerate(headers)]
    out.append("</tr></thead><tbody>")
    for k, r in enumerate(rows):
        rc = row_classes[k] if row_classes else ""
        out.append(f'<tr class="{rc}">' if rc else "<tr>")
        for i, c in enumerate(r):
            text, v, style = (c + (None,) * (3 - len(c))) if isinstance(c, tuple) else (c, None, None)
            attrs = (' class="l"' if i in left else "") + \
                    (f' data-v="{esc(v)}"' if v is not None else "") + \
                    (f' style="{style}"' if style else "")
            out.append(f"<td{attrs}>{esc(text)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def df_table(df: pd.DataFrame, left: int = 1) -> str:
    """`df` as a sortable table: its first `left` columns and every column of text left-aligned."""
    def cell(v):
        if isinstance(v, float):
            return (num(v, ".4g"), "" if math.isnan(v) else repr(v))
        return "" if v is None else str(v)  # table() escapes it

    text = {i for i, c in enumerate(df.columns) if not pd.api.types.is_numeric_dtype(df[c])
            and not pd.to_numeric(df[c], errors="coerce").notna().any()}
    return table(list(df.columns), [[cell(v) for v in r] for r in df.itertuples(index=False)],
                 left=set(range(left)) | text)


class Page:
    """An HTML page built from parts; `figure` adds a plotly figure as a div (plotly.js is in the
    head once)."""

    def __init__(self, title: str):
        self.title = title
        self.parts: list[str] = [f"<h1>{esc(title)}</h1>"]
        self.n_figures = 0

    def add(self, *parts: str) -> Page:
        self.parts.extend(parts)
        return self

    def h(self, level: int, text: str, anchor: str | None = None) -> Page:
        a = f' id="{esc(anchor)}"' if anchor else ""
        return self.add(f"<h{level}{a}>{esc(text)}</h{level}>")

    def p(self, text: str, cls: str = "") -> Page:
        return self.add(f'<p class="{cls}">{esc(text)}</p>' if cls else f"<p>{esc(text)}</p>")

    def figure(self, fig, name: str | None = None, caption: str = "") -> Page:
        """A plotly figure, or a figure dict as render_plotly makes (written as it is: plotly's
        validation of a figure's every property was most of a report's time).  `name`: the div's
        id, `fig-<name>` (a figure's name, as its PNG's in report.md)."""
        import plotly.io as pio

        self.n_figures += 1
        self.add(pio.to_html(fig, full_html=False, include_plotlyjs=False,
                             div_id=f"fig-{name}" if name else f"fig{self.n_figures}",
                             validate=not isinstance(fig, dict),
                             config={"displaylogo": False, "responsive": True}))
        return self.p(caption, "note caption") if caption else self

    def write(self, file: Path) -> Path:
        from plotly.offline import get_plotlyjs

        js = get_plotlyjs() if self.n_figures else ""
        doc = ["<!DOCTYPE html><html><head><meta charset=\"utf-8\">",
               f"<title>{esc(self.title)}</title><style>{CSS}</style>",
               f"<script>{ERRORS_JS}</script>", f"<script>{js}</script>" if js else "",
               "</head><body><div id=\"page-errors\"></div>", *self.parts,
               f"<script>{SORT_JS}</script></body></html>"]
        file = Path(file)
        file.write_text("\n".join(doc), encoding="utf-8")
        return file


def header(page: Page, meta: dict, out: Path, results_dir: Path) -> None:
    """Where and when the run ran, and links to its result tables (relative: they work from
    file:// and when both directories are copied together)."""
    m = meta.get("machine", {})
    rows = [["machine", f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores"],
            ["commit", (meta.get("git_commit") or "?")[:12]],
            ["lock sha256", (meta.get("lock_sha256") or "?")[:16]],
            ["started", meta.get("start", "?")], ["ended", meta.get("end", "?")]]
    if meta.get("resumed"):
        rows.append(["resumed", ", ".join(meta["resumed"])])
    if timing_note(meta):
        rows.append(["timings", timing_note(meta)])
    page.add(table(["", ""], rows, left=2, sortable=False))
    links = []
    for name in ("results.csv", "results.parquet", "meta.json", "references.json"):
        if (results_dir / name).exists():
            rel = os.path.relpath(results_dir / name, out)
            links.append(f'<a href="{esc(rel)}">{esc(name)}</a>')
    if links:
        page.add("<p>Data: " + " · ".join(links) + "</p>")


def references_table(refs: list[dict]) -> str:
    rows = [[r["fixture"], num(r["kappa"], "g"), num(r.get("cost"), ".6f"),
             r.get("second_method", ""), num(r.get("second_cost"), ".6f"),
             num(r.get("disagreement"), ".2e"), num(r.get("richardson"), ".6f"),
             num(r.get("spread"), ".3%"),
             "FLAGGED: " + "; ".join(r["flags"]) if r.get("flagged") else "ok"] for r in refs]
    return table(["fixture", "kappa", "reference J", "second method", "its J", "disagreement",
                  "Richardson", "spread", "flag"], rows, left=1)


def heat(v: float, lo: float, hi: float) -> str:
    """A cell's background: green at lo, red at hi, on a log scale."""
    if v is None or not np.isfinite(v) or v <= 0:
        return "background:hsl(120,55%,82%)" if v is not None and v == 0 else ""
    t = min(max(math.log10(v / lo) / math.log10(hi / lo), 0.0), 1.0)
    return f"background:hsl({120 * (1 - t):.0f},65%,80%)"
