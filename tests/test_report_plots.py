"""The plots of a small sweep: the PNGs hide no data (no legend covers a drawn point, an annotation
or an axis label, measured with the renderer's own bounding boxes); report.html is self-contained
and marks each row by its flag."""

import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import plotly.graph_objects as go  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from report_run import small_run  # noqa: E402

from bench.report import html_page as H  # noqa: E402
from bench.report.sweep_html import pareto_figure  # noqa: E402
from bench.report.sweep_report import _load, gap_vs_grid_fig, pareto_fig, torque_phase_figs  # noqa: E402


def covered(fig) -> list[str]:
    """Every drawn point, annotation or label of `fig` that lies under one of its legends."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    legends = [lg for lg in fig.legends + [ax.get_legend() for ax in fig.axes] if lg is not None]
    found = []
    for lg in legends:
        box = lg.get_window_extent(r)
        for ax in fig.axes:
            area = ax.get_window_extent(r)
            pts = []
            for line in ax.lines:
                xy = line.get_transform().transform(np.asarray(line.get_xydata(), float))
                pts += [(p, f"point of {line.get_label()}") for p in xy if np.all(np.isfinite(p))]
            for c in ax.collections:
                if isinstance(c, PathCollection):
                    xy = c.get_offset_transform().transform(c.get_offsets())
                    pts += [(p, "scatter point") for p in xy]
            for p, what in pts:  # points outside the axes are clipped away: not drawn
                if area.contains(*p) and box.contains(*p):
                    found.append(f"{what} at {p.round(1)}")
            texts = list(ax.texts) + [ax.title, ax.xaxis.label, ax.yaxis.label]
            texts += ax.get_xticklabels() + ax.get_yticklabels()
            for t in texts:
                if t.get_visible() and t.get_text() and t.get_window_extent(r).overlaps(box):
                    found.append(f"label {t.get_text()!r}")
    return found


def test_the_check_finds_a_legend_over_the_data():
    """A legend put in the middle of a plot whose data fill it is caught (the check can fail)."""
    fig, ax = plt.subplots()
    x = np.linspace(0, 1, 50)
    ax.plot(x, x, "o", label="diagonal")
    ax.annotate("a label", (0.5, 0.5))
    ax.legend(loc="center")
    found = covered(fig)
    plt.close(fig)
    assert any(f.startswith("point of diagonal") for f in found)
    assert "label 'a label'" in found


def test_no_legend_covers_a_point_or_a_label(tmp_path_factory):
    results, _ = small_run(tmp_path_factory)
    df = _load(results)
    figs = {f"pareto {fx}": pareto_fig(df, fx) for fx in df.fixture.unique()}
    figs["gap vs grid"] = gap_vs_grid_fig(df)
    for fx in df.fixture.unique():
        for kappa in df.kappa.unique():
            got = torque_phase_figs(df, results, fx, kappa)
            assert got is not None  # the small sweep keeps its profiles
            figs[f"torques {fx} {kappa:g}"], figs[f"phase {fx} {kappa:g}"] = got
    problems = {}
    for name, fig in figs.items():
        assert fig.legends or any(ax.get_legend() for ax in fig.axes), name  # there is a legend
        found = covered(fig)
        if found:
            problems[name] = found[:5]
        plt.close(fig)
    assert problems == {}


def test_an_off_scale_label_stays_inside_its_axes(tmp_path_factory):
    """Pareto plots pin an off-scale row to the top edge with a label: the label is drawn inside
    the axes, wherever the point is (else it could run under the legend beside them)."""
    results, _ = small_run(tmp_path_factory)
    df = _load(results).copy()
    # two rows made off scale (10x the cost, status failed), one at each end of the time axis
    sub = df[(df.fixture == "arch") & df.cost.notna()].sort_values("compute_s")
    for i in (sub.index[0], sub.index[-1]):
        df.loc[i, ["cost", "status"]] = [df.loc[i, "cost"] * 10, "failed"]
    fig = pareto_fig(df, "arch")
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    labels = [t for ax in fig.axes for t in ax.texts if "off scale" in t.get_text()]
    assert len(labels) == 2
    for t in labels:
        inner = t.axes.get_window_extent(r)
        box = t.get_window_extent(r)
        assert inner.x0 <= box.x0 and box.x1 <= inner.x1 and inner.y0 <= box.y0 and box.y1 <= inner.y1
    assert covered(fig) == []
    plt.close(fig)


def test_the_page_is_self_contained(tmp_path_factory):
    page = small_run(tmp_path_factory)[1] / "report.html"
    # the page's markup, without what is inside its scripts (plotly.js holds URLs as strings)
    text = re.sub(r"(<script[^>]*>).*?</script>", r"\1</script>", page.read_text(), flags=re.S)
    assert not re.search(r"<script[^>]*\bsrc=", text)  # every script inline
    assert not re.search(r"<link[^>]*\bhref=", text)  # no style sheet from anywhere
    assert not re.search(r"<(img|iframe)[^>]*\bsrc=[\"']https?:", text)
    assert text.count("<script") >= 3 and "Plotly.newPlot" in page.read_text()
    for a in re.findall(r'<a href="([^"]+)"', text):  # links to the run's tables, relative
        assert not a.startswith(("http:", "https:", "/")), a
        assert (page.parent / a).exists(), a


def test_the_pareto_plot_marks_each_row_by_its_flag(tmp_path_factory):
    """Every row with a cost and a time is a point, its hover names it; filled `ok`, dotted
    `repaired`, hollow otherwise (from the row's own status and repair, read independently)."""
    results, _ = small_run(tmp_path_factory)
    df = _load(results)
    sty = H.styles(df.solver.unique())
    for fx in df.fixture.unique():
        fig = go.Figure(pareto_figure(df, fx, sty))  # a dict: read back through plotly's API
        seen = {}
        for tr in fig.data:
            syms = tr.marker.symbol if isinstance(tr.marker.symbol, tuple) else [tr.marker.symbol]
            for cd, sym in zip(tr.customdata, syms, strict=True):
                seen[(cd[0], cd[1], cd[2], cd[3])] = (cd[8], sym)
        sub = df[(df.fixture == fx) & df.cost.notna() & df.compute_s.notna()]
        assert len(seen) == len(sub) > 0
        for r in sub.itertuples():
            f, sym = seen[(r.solver, r.grid_label, r.status, H.num(r.cost, ".6f"))]
            repaired = r.status == "optimal" and (r.repair_scale < 1 or not r.feasible)
            assert f == ("repaired" if repaired else "ok" if r.status == "optimal" else r.status)
            base = sty[r.solver][1]
            want = {"ok": [base], "repaired": [base + "-dot"], "inaccurate": [base + "-open-dot"]}
            assert sym in want.get(f, [base + "-open", "triangle-up-open"]), (r, sym)
