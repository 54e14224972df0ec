"""report.html opened in a real browser (headless Chromium, network blocked): plotly draws every
figure with data, the page raises no script error, the tables sort, and nothing loads from a URL.

Without Chromium the browser tests skip with one line saying how to get it; CI (.ci/run) installs
it and sets TRAJBENCH_BROWSER_TEST=required, which makes them mandatory.  With
TRAJBENCH_REPORT_SCREENSHOT=FILE the screenshot is also copied there."""

import os
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from report_run import small_run

from bench.report import html_page as H

BROWSER = os.environ.get("TRAJBENCH_CHROMIUM") or shutil.which("chromium") or \
    shutil.which("chromium-browser")


REQUIRED = os.environ.get("TRAJBENCH_BROWSER_TEST") == "required"
if BROWSER is None and not REQUIRED:  # one line for the whole module, before its sweep is built
    pytest.skip("no Chromium: `apt-get install chromium` (Debian) runs the browser tests",
                allow_module_level=True)


@pytest.fixture(scope="module")
def chromium():
    if BROWSER is None:
        pytest.fail("TRAJBENCH_BROWSER_TEST=required but no chromium on PATH")
    return BROWSER


def _chromium(browser, tmp_path, url, *extra, timeout=180):
    """Run headless Chromium on `url`; the network is blocked (every host name fails to resolve),
    so a page that needed anything from a URL would show it."""
    cmd = [browser, "--headless=new", "--disable-gpu", "--no-sandbox", "--no-first-run",
           f"--user-data-dir={tmp_path / 'chrome-profile'}", "--host-resolver-rules=MAP * ~NOTFOUND",
           "--virtual-time-budget=15000", "--enable-logging=stderr", "--v=0", *extra, url]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, res.stderr[-2000:]
    return res


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    results, rep = small_run(tmp_path_factory)
    return results, rep / "report.html"


def test_plotly_draws_every_figure_with_data_and_no_script_error(chromium, report, tmp_path):
    results, page = report
    n_figs = len(re.findall(r'<div id="fig-', page.read_text()))
    # the gap against the grid, a Pareto plot per fixture, torques and phase per (fixture, kappa)
    assert n_figs >= 1 + 2 + 2 * 4
    res = _chromium(chromium, tmp_path, page.as_uri(), "--dump-dom")
    dom = res.stdout
    assert dom.count('class="main-svg"') >= n_figs  # plotly drew each one
    assert len(re.findall(r'class="[^"]*js-plotly-plot', dom)) == n_figs
    # in the Pareto plots a marker per row with a time, drawn as an SVG path of class "point"
    parts = re.split(r'<div id="fig-', dom)[1:]
    points = sum(len(re.findall(r'<path class="point[ "]', p)) for p in parts
                 if p.startswith("pareto_"))
    assert points == len(pd.read_csv(results / "results.csv").dropna(subset=["compute_s"]))
    assert _problems(dom, res.stderr) == []
    shot = tmp_path / "report.png"
    _chromium(chromium, tmp_path, page.as_uri(), f"--screenshot={shot}", "--window-size=1280,2000",
              "--hide-scrollbars")
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[:2] == (2000, 1280)
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200  # drawn plots and tables, not a blank or an error page
    target = os.environ.get("TRAJBENCH_REPORT_SCREENSHOT")
    if target:  # 256 colours: the docs' picture stays small (< 300 kB)
        from PIL import Image

        Image.open(shot).convert("RGB").quantize(256).save(target, optimize=True)


def _problems(dom: str, stderr: str) -> list[str]:
    """What the page's error box caught and the console errors Chromium logged."""
    box = re.search(r'<div id="page-errors">(.*?)</div>', dom, re.S)
    found = ["no error box"] if box is None else [box.group(1).strip()] if box.group(1).strip() else []
    return found + [ln for ln in stderr.splitlines() if ":CONSOLE" in ln
                    and re.search(r"error|uncaught|failed", ln, re.I)]


def test_a_script_error_is_caught_by_both_checks(chromium, tmp_path):
    page = H.Page("broken")
    page.add("<script>console.error('boom'); notDefined();</script>")
    f = page.write(tmp_path / "broken.html")
    res = _chromium(chromium, tmp_path, f.as_uri(), "--dump-dom")
    found = _problems(res.stdout, res.stderr)
    assert any("notDefined" in x and "CONSOLE" not in x for x in found)  # the page's own box
    assert any("CONSOLE" in x and "boom" in x for x in found)  # and Chromium's console log


def test_a_click_on_a_header_sorts_the_table_by_number(chromium, tmp_path):
    page = H.Page("sort")
    page.add(H.table(["name", "value"], [["a", ("10", "10")], ["b", ("9", "9")], ["c", ("-1e3", "-1000")],
                                         ["d", ("2", "2")]]))
    f = page.write(tmp_path / "sort.html")
    f.write_text(f.read_text().replace(
        "</body>", "<script>document.querySelectorAll('th')[1].click();</script></body>"))
    dom = _chromium(chromium, tmp_path, f.as_uri(), "--dump-dom").stdout
    names = re.findall(r'<tr><td class="l">(\w)</td>', dom)
    assert names == ["c", "d", "b", "a"]  # numeric order: as text 10 < 2 < 9 would come first
