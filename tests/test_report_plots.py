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

from bench.report import render_plotly, render_png, sweep_figures  # noqa: E402
from bench.report.common import solver_styles  # noqa: E402
from bench.report.sweep_report import _load, best_profiles  # noqa: E402


def pareto_fig(df, fx):
    return render_png.render(sweep_figures.pareto(df, fx, solver_styles(df.solver.unique())))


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
    sty = solver_styles(df.solver.unique())
    figs = {f"pareto {fx}": pareto_fig(df, fx) for fx in df.fixture.unique()}
    figs["gap vs grid"] = render_png.render(sweep_figures.gap_vs_grid(df, sty))
    for fx in df.fixture.unique():
        for kappa in df.kappa.unique():
            got = best_profiles(df, results, fx, kappa)
            assert got is not None  # the small sweep keeps its profiles
            figs[f"torques {fx} {kappa:g}"], figs[f"phase {fx} {kappa:g}"] = [
                render_png.render(f) for f in sweep_figures.profiles(got, fx, kappa, sty)]
    problems = {}
    for name, fig in figs.items():
        assert fig.legends or any(ax.get_legend() for ax in fig.axes), name  # there is a legend
        found = covered(fig)
        if found:
            problems[name] = found[:5]
        plt.close(fig)
    assert problems == {}


def test_an_off_scale_row_is_drawn_whole_and_labelled_inside_its_axes(tmp_path_factory):
    """Pareto plots draw an off-scale row in a band at the top with a label: the marker lies
    wholly inside the axes (not cut at the edge) and so does the label, wherever the point is
    (else it could run under the legend beside them)."""
    results, _ = small_run(tmp_path_factory)
    df = _load(results).copy()
    # two rows made off scale, one at each end of the time axis: 100x the cost, and no cost
    sub = df[(df.fixture == "arch") & df.cost.notna()].sort_values("compute_s")
    i, j = sub.index[0], sub.index[-1]
    df.loc[i, ["cost", "gap", "status"]] = [df.loc[i, "cost"] * 100, 99.0, "failed"]
    df.loc[j, ["cost", "gap", "status"]] = [np.nan, np.nan, "failed"]
    fig = pareto_fig(df, "arch")
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    labels = [t for ax in fig.axes for t in ax.texts if t.get_gid() == "off-scale"]
    assert sorted(t.get_text().split(": ")[1] for t in labels) == ["+9.9e+03 %", "failed"]
    for t in labels:
        inner = t.axes.get_window_extent(r)
        box = t.get_window_extent(r)
        assert inner.x0 <= box.x0 and box.x1 <= inner.x1 and inner.y0 <= box.y0 and box.y1 <= inner.y1
        ms = [ln for ln in t.axes.lines if ln.get_marker() == "^" and len(ln.get_xdata())]
        assert ms
        for ln in ms:  # the marker's whole extent, drawn, lies inside the axes
            assert ln.get_window_extent(r).y1 <= inner.y1 and ln.get_window_extent(r).y0 >= inner.y0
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
    """Every row with a time is a point, its hover names it; filled `ok`, dotted `repaired`,
    hollow otherwise (from the row's own status and repair, read independently)."""
    results, _ = small_run(tmp_path_factory)
    df = _load(results).copy()
    arch = df[(df.fixture == "arch") & df.cost.notna()].index
    df.loc[arch[0], ["feasible", "repair_scale"]] = [False, 0.97]
    df.loc[arch[1], "status"] = "inaccurate"
    df.loc[arch[2], "status"] = "failed"
    sty = solver_styles(df.solver.unique())
    seen_flags = set()
    for fx in df.fixture.unique():
        # a dict: read back through plotly's API, which validates every property
        fig = go.Figure(render_plotly.render(sweep_figures.pareto(df, fx, sty)))
        seen = {}
        for tr in fig.data:
            for key, text, sym in zip(tr.customdata, tr.text, tr.marker.symbol, strict=True):
                assert key not in seen
                seen[key] = (text, sym)
        sub = df[(df.fixture == fx) & df.compute_s.notna()]
        assert len(seen) == len(sub) > 0
        for r in sub.itertuples():
            text, sym = seen[r.key]
            assert text.startswith(f"<b>{r.solver}</b> {r.grid_label}<br>status {r.status}")
            repaired = r.status == "optimal" and (r.repair_scale < 1 or not r.feasible)
            f = "repaired" if repaired else "ok" if r.status == "optimal" else r.status
            seen_flags.add(f)
            base = sty[r.solver]["marker"]
            want = {"ok": base, "repaired": base + "-dot", "inaccurate": base + "-open-dot"}
            assert sym == want.get(f, base + "-open"), (r, sym)
    assert seen_flags >= {"ok", "repaired", "inaccurate", "failed"}
