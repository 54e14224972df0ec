"""A figure specification (bench.report.figures) as a plotly figure dict, for report.html: the
same panels, points, lines and labels as its PNG, plus a hover per point and a legend a click
filters.  Plotly has no symmetric log axis: such a panel's values are mapped by figures.symlog and
its ticks named with their true values."""

from __future__ import annotations

import base64
import functools
import json
import math

import numpy as np

from bench.report.figures import Figure, Panel, symlog, symlog_ticks

SUFFIX = {"filled": "", "rim": "-dot", "hollow": "-open", "hollow-dot": "-open-dot"}


def _y(p: Panel, v: float) -> float:
    """A y value in the panel's axis units (plotly takes log axes' annotations in decades)."""
    return symlog(v) if p.yscale == "symlog" else v


def _trace(s, p: Panel, k: int, shown: set) -> dict:
    """The series as a scatter trace; its legend entry only where its group is first drawn (a
    panel per kappa draws each solver again)."""
    x_ref, y_ref = axis_ref(k)
    if s.mode == "box":  # every point shown beside its box, its hover the row
        return {"type": "box", "name": s.name, "y": typed(s.y), "boxpoints": "all",
                "jitter": 0.4, "xaxis": x_ref, "yaxis": y_ref, "showlegend": False,
                **({"text": s.hover} if s.hover is not None else {})}
    n = len(s.x)
    fills = [s.fill(i) for i in range(n)]
    tr = {"type": "scatter", "mode": s.mode, "name": s.name, "legendgroup": s.group or s.name,
          "showlegend": s.legend and (s.group or s.name) not in shown,
          "x": typed(s.x), "y": typed([_y(p, v) for v in s.y]),
          "xaxis": x_ref, "yaxis": y_ref,
          "line": {"color": s.color, "dash": s.dash, "width": s.width},
          "marker": {"color": s.color, "size": s.size + 2,
                     "symbol": [s.marker + SUFFIX[f] for f in fills],
                     "line": {"color": ["black" if f == "rim" else s.color for f in fills],
                              "width": [2 if f == "rim" else 1 for f in fills]}}}
    if s.legend:
        shown.add(s.group or s.name)
    if s.err_lo is not None:
        tr["error_y"] = {"type": "data", "symmetric": False, "array": list(s.err_hi),
                         "arrayminus": list(s.err_lo), "color": s.color, "thickness": 1}
    if s.keys is not None:  # the rows drawn, for whoever reads the page's data
        tr["customdata"] = s.keys
    if s.hover is not None:
        tr |= {"text": s.hover, "hovertemplate": "%{text}<extra></extra>"}
    return tr


def _axes(layout: dict, p: Panel, k: int) -> None:
    xa, ya = layout[axis_key("x", k)], layout[axis_key("y", k)]
    xa["title"] = {"text": p.xlabel}
    ya["title"] = {"text": p.ylabel}
    if p.xscale == "log":
        xa["type"] = "log"
    if p.yscale == "log":
        ya["type"] = "log"
    if p.ylim is not None:
        lo, hi = p.ylim
        ya["range"] = ([math.log10(lo), math.log10(hi)] if p.yscale == "log"
                       else [_y(p, lo), _y(p, hi)])
    if p.yscale == "symlog":
        ticks = p.yticks if p.yticks is not None else symlog_ticks(*(p.ylim or (0.0, 100.0)))
        ya |= {"tickmode": "array", "tickvals": [symlog(v) for v, _ in ticks],
               "ticktext": [t for _, t in ticks], "zeroline": False}
    elif p.yticks is not None:
        ya |= {"tickmode": "array", "tickvals": [v for v, _ in p.yticks],
               "ticktext": [t for _, t in p.yticks]}


def _labels(p: Panel, k: int) -> list[dict]:
    """Each label beside its point, running towards the inside of the x range."""
    x_ref, y_ref = axis_ref(k)
    xs = [v for s in p.series for v in s.x if math.isfinite(v) and (v > 0 or p.xscale != "log")]
    fx = (lambda v: math.log10(v)) if p.xscale == "log" else (lambda v: v)
    lo, hi = (min(map(fx, xs)), max(map(fx, xs))) if xs else (0.0, 1.0)
    out = []
    for lab in p.labels:
        right = hi > lo and (fx(lab.x) - lo) / (hi - lo) > 0.5
        out.append({"x": fx(lab.x), "y": _y(p, lab.y), "xref": x_ref, "yref": y_ref,
                    "text": lab.text, "showarrow": False, "font": {"size": 10},
                    "xanchor": "right" if right else "left", "xshift": -7 if right else 7,
                    "yanchor": "top", "yshift": -4})
    return out


def render(fig: Figure, title: bool = True) -> dict:
    """`title`: False where the page's heading above the plot already says it."""
    stacked = fig.columns == 1 and fig.rows > 1
    titles = [p.title for p in fig.panels] if any(p.title for p in fig.panels) else None
    layout = subplots(fig.rows, fig.columns, titles=titles, shared_x=stacked,
                      vspace=0.03 if stacked else None)
    data, shapes, notes, shown = [], [], [], set()
    for k, p in enumerate(fig.panels, start=1):
        data += [_trace(s, p, k, shown) for s in p.series]
        for h in p.hlines:
            sh = hline(_y(p, h.y), k, {"color": h.color, "dash": h.dash, "width": h.width})
            if h.name:
                sh |= {"name": h.name, "showlegend": k == 1}
            shapes.append(sh)
        notes += _labels(p, k)
        _axes(layout, p, k)
    if shapes:
        layout["shapes"] = shapes
    if notes:
        layout["annotations"] = layout.get("annotations", []) + notes
    layout |= {"height": fig.height, "margin": {"t": 80 if title else 40, "b": 40}}
    if title:
        layout["title"] = {"text": fig.title}
    # every series is its own legend group: without a gap between groups the entries fit
    layout["legend"] = {"tracegroupgap": 0, "font": {"size": 11}}
    if fig.legend_title:
        layout["legend"]["title"] = {"text": fig.legend_title}
    return figure_dict(data, layout)


# Figures as plain dicts, in plotly's JSON schema: what go.Figure + make_subplots + add_hline
# produce, without their validation (tests/test_report_speed_content.py compares the two).

def typed(a) -> dict:
    """A float array as plotly's typed-array JSON (base64 little-endian f8), as plotly writes a
    numpy array itself: compact, and every bit of every number kept."""
    v = np.ascontiguousarray(np.asarray(a, dtype="<f8"))
    return {"dtype": "f8", "bdata": base64.b64encode(v.tobytes()).decode("ascii")}


@functools.cache
def _template() -> str:
    import plotly.io as pio

    return json.dumps(pio.templates[pio.templates.default].to_plotly_json())


def figure_dict(data: list[dict], layout: dict) -> dict:
    """A figure with plotly's default template, as go.Figure writes it (the look of the page)."""
    return {"data": data, "layout": {"template": json.loads(_template()), **layout}}


def axis_ref(k: int) -> tuple[str, str]:
    """The k-th subplot's (x, y) axis names, as traces and shapes refer to them."""
    return ("x", "y") if k == 1 else (f"x{k}", f"y{k}")


def axis_key(letter: str, k: int) -> str:
    """The k-th subplot's layout key: xaxis, xaxis2, ..."""
    return f"{letter}axis" if k == 1 else f"{letter}axis{k}"


def hline(y: float, k: int, line: dict) -> dict:
    """A horizontal line across the k-th subplot at y (add_hline's shape)."""
    x, yref = axis_ref(k)
    return {"line": line, "type": "line", "x0": 0, "x1": 1, "xref": f"{x} domain",
            "y0": y, "y1": y, "yref": yref}


def subplots(rows: int, cols: int, titles: list[str] | None = None, shared_x: bool = False,
             vspace: float | None = None) -> dict:
    """make_subplots' layout of a rows x cols grid (subplot k counts along the rows from the top
    left): the axes' domains, their anchors, titles as annotations, the x axes of a column matched
    to the bottom one when shared."""
    hs = 0.2 / cols  # make_subplots' default spacings
    vs = ((0.5 if titles is not None else 0.3) / rows) if vspace is None else vspace
    w, h = (1.0 - hs * (cols - 1)) / cols, (1.0 - vs * (rows - 1)) / rows
    layout, notes = {}, []
    for r in range(rows):
        for c in range(cols):
            k = r * cols + c + 1
            x0, y0 = sum([w] * c) + c * hs, sum([h] * (rows - 1 - r)) + (rows - 1 - r) * vs
            xd, yd = [x0, x0 + w], [min(y0, 1.0), min(y0 + h, 1.0)]
            x, y = axis_ref(k)
            layout[axis_key("x", k)] = {"anchor": y, "domain": xd}
            layout[axis_key("y", k)] = {"anchor": x, "domain": yd}
            if shared_x and r < rows - 1:
                layout[axis_key("x", k)] |= {"matches": axis_ref((rows - 1) * cols + c + 1)[0],
                                            "showticklabels": False}
            if titles and k <= len(titles) and titles[k - 1]:
                notes.append({"font": {"size": 16}, "showarrow": False, "text": titles[k - 1],
                              "x": sum(xd) / 2.0, "xanchor": "center", "xref": "paper",
                              "y": yd[1], "yanchor": "bottom", "yref": "paper"})
    if notes:
        layout["annotations"] = notes
    return layout
