"""The run's interactive page, results.html, as a user gets it from ``quadcosim run``.

- one self-contained file: plotly.js and the data inline, no script, style or link from
  anywhere else; the scenario's name and the summary metrics on it; at most 20,000 points per
  curve (the PNG figures' decimation);
- in headless Chromium (tests/browser.py), with every request but the file refused: no
  console error, both figures drawn (the plotly traces, the SVG line paths, the WebGL canvas
  of the 3-D scene, the path's and the reference's colours on screen), the hover reads every
  row at one instant and moves the 3-D cursor there, a drag zooms the one time axis; a
  screenshot in the test's folder;
- the options: on by default, ``--no-plots`` turns it off unless ``--html``, ``--no-html``
  and ``record.html`` choose the page alone; a run that cannot draw it writes none.
"""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest

from quadcosim.cli import main as quadcosim
from quadcosim.orchestrator.tables import read_table
from quadcosim.pages import Page, plotly_bundle
from quadcosim.paper.figures import MAX_POINTS
from quadcosim.paper.interactive import results_page
from quadcosim.paper.project import load
from quadcosim.paper.run import wants_html

from ..browser import colour_fraction, open_page
from .conftest import REPO

PAPER = REPO / "scenarios" / "paper.toml"
PNGS = {"fig2_path_3d.png", "fig3_positions.png", "fig4_attitudes.png",
        "fig5_inputs_disturbances.png"}


@pytest.fixture(scope="module")
def paper_run(project_fmus, tmp_path_factory):
    """The paper's run as the README's user runs it: its folder and the command's time."""
    out = tmp_path_factory.mktemp("paper-page")
    start = time.perf_counter()
    assert quadcosim(["run", str(PAPER), "--out", str(out), "--no-progress"]) == 0
    return out, time.perf_counter() - start


def test_results_page_is_one_file_that_needs_no_network(paper_run):
    out, _ = paper_run
    page = out / "results.html"
    summary = json.loads((out / "summary.json").read_text())
    assert "results.html" in summary["files"] and PNGS <= set(summary["files"])
    text = page.read_text(encoding="utf-8")
    size = page.stat().st_size
    assert 4e6 < size < 8e6, size  # plotly.js (4.8 MB) and the decimated data
    # every script inline: no src, no link, no address of anything to load outside
    # plotly.js itself (whose text names addresses it never loads for these plots: the
    # browser test refuses every request, and sees none)
    bundle, _ = plotly_bundle()
    assert text.count(bundle) == 1
    ours = text.replace(bundle, "")
    assert not re.search(r"<script[^>]*\ssrc\s*=", ours, re.I)
    assert not re.search(r"<link\b", ours, re.I)
    assert not re.search(r"""(src|href|url)\s*[=(]\s*["']?\s*(https?:)?//""", ours, re.I)
    assert ours.count("<script") == 3  # plotly.js, the data, the page's script
    assert "<title>paper — quadcosim results</title>" in text and "<h1>paper</h1>" in text
    metrics = summary["metrics"]
    assert f"<td>{metrics['position']['rmse_3d_m']:.4g}</td>" in text  # 0.01974
    peak = metrics["disturbance_responses"][1]["peak_deg"]
    assert f"<td>{peak:.3f}</td>" in text  # the roll step's 1.135 deg
    assert "every 3rd recorded row: 13,334 points per curve" in text
    assert "Helix tracking with disturbance moment steps" in text  # the description


def test_results_page_in_chromium(paper_run, tmp_path):
    out, run_s = paper_run
    time_s, columns = read_table(out / "results.csv")

    def interact(page, loaded):
        box = page.locator("#series").bounding_box()
        loaded.extra["series_box"] = box
        # over the top row (the figure's title and margin are 50 px), at the middle
        page.mouse.move(box["x"] + 0.4 * box["width"], box["y"] + 120)
        page.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + 130, steps=4)
        page.wait_for_function("() => document.getElementById('path3d').data[3].name"
                               ".startsWith('cursor t = ')", timeout=10_000)
        loaded.extra["hover"] = page.evaluate(
            "() => document.querySelector('#series .hoverlayer').textContent")
        loaded.extra["cursor"] = page.evaluate(
            "() => { const d = document.getElementById('path3d').data[3];"
            " return [d.name, d.x[0], d.y[0], d.z[0]]; }")
        loaded.extra["longest_trace"] = page.evaluate(
            "() => Math.max(...[...document.querySelectorAll('.js-plotly-plot')].flatMap("
            "(p) => p.data.map((d) => (d.x || []).length)))")
        page.locator("#path3d").screenshot(path=str(tmp_path / "path3d.png"))
        page.locator("#series").screenshot(path=str(tmp_path / "series.png"))
        loaded.extra["scene_png"] = (tmp_path / "path3d.png").read_bytes()
        loaded.extra["series_png"] = (tmp_path / "series.png").read_bytes()
        # drag across a fifth of the width of the top row: the one time axis zooms
        y = box["y"] + 130
        page.mouse.move(box["x"] + 0.3 * box["width"], y)
        page.mouse.down()
        page.mouse.move(box["x"] + 0.5 * box["width"], y, steps=8)
        page.mouse.up()
        page.wait_for_timeout(300)
        loaded.extra["zoomed"] = page.evaluate(
            "() => document.getElementById('series')._fullLayout.xaxis.range")
        # each y axis fitted to the data in view: the 3-D error row (axis 4) to its
        # centimetres after the transient, no longer to the 0.7 m of the start
        loaded.extra["error_range"] = page.evaluate(
            "() => document.getElementById('series')._fullLayout.yaxis4.range")

    # a window as tall as the page, so that the pointer reaches every plot without scrolling
    loaded = open_page(out / "results.html", tmp_path, "results", height=2600,
                       actions=interact)
    timing = {"run_s": run_s, "load_s": loaded.load_s,
              "rendered_ms": loaded.drawn["rendered_ms"],
              "size_bytes": (out / "results.html").stat().st_size,
              "page_size_px": loaded.page_size, "screenshot": str(loaded.screenshot)}
    (tmp_path / "timing.json").write_text(json.dumps(timing, indent=1))
    print(f"results.html: {timing}")

    assert loaded.errors == [], loaded.errors
    assert loaded.requests == []
    drawn = loaded.drawn
    assert drawn["error"] is None and drawn["rendered"] == "2"
    assert drawn["plots"] == 2 and drawn["gl_canvases"] >= 1
    # 3-D: reference, path, start, cursor; time plots: 6 positions, the error, 9 attitudes,
    # U1, 3 torques, the 3 disturbances that act — each a drawn SVG line
    assert drawn["traces"] == {"path3d": 4, "series": 23}
    assert drawn["lines"] == 23
    assert loaded.extra["longest_trace"] == 13_334 <= MAX_POINTS
    assert colour_fraction(loaded.extra["scene_png"], (31, 119, 180)) > 0.002  # the path
    assert colour_fraction(loaded.extra["scene_png"], (214, 39, 40)) > 0.0005  # reference
    assert colour_fraction(loaded.extra["series_png"], (31, 119, 180)) > 0.002
    # one cursor reads every row at one instant...
    hover = loaded.extra["hover"]
    for name in ("x reference", "|p − p_ref|", "θ_d (H∞ filtered)", "U1 thrust", "τ_ψ",
                 "dist_tau_phi (N·m)"):
        assert name in hover, (name, hover)
    # ...and puts the 3-D cursor on the path at that instant (32-bit floats on the page)
    name, x, y, z = loaded.extra["cursor"]
    at = float(name.removeprefix("cursor t = ").removesuffix(" s"))
    row = int(np.argmin(np.abs(time_s[::3] - at))) * 3
    assert 10 < at < 35, at
    np.testing.assert_allclose([x, y, z], [columns[f"plant.{a}"][row] for a in "xyz"],
                               rtol=1e-6, atol=1e-6)
    lo, hi = loaded.extra["zoomed"]
    assert 0 < hi - lo < 20 and 5 < lo < hi < 30, (lo, hi)
    assert loaded.extra["error_range"][1] < 0.1, loaded.extra["error_range"]
    assert loaded.load_s < 60
    assert loaded.screenshot.stat().st_size > 50_000


def test_page_options(project_fmus, tmp_path):
    """On by default; --no-plots turns figures and page off, --html brings the page back;
    --no-html and record.html choose the page alone. A 2 s run: its page shows n/a."""
    scenario = load(PAPER, ["stop_time=2"])
    assert wants_html(scenario) is True
    assert wants_html(scenario, plots=False) is False
    assert wants_html(scenario, plots=False, html=True) is True
    assert wants_html(scenario, html=False) is False
    assert wants_html(load(PAPER, ["record={plots=false}"])) is False
    assert wants_html(load(PAPER, ["record={html=false}"])) is False
    assert wants_html(load(PAPER, ["record={plots=false, html=true}"])) is True
    assert wants_html(load(PAPER, ["record={html=true}"]), plots=False) is False

    def files(name: str, *options: str) -> set[str]:
        out = tmp_path / name
        assert quadcosim(["run", str(PAPER), "--set", "stop_time=2", "--out", str(out),
                          "--no-progress", *options]) == 0
        return {p.name for p in out.iterdir()}

    assert files("page-only", "--no-plots", "--html") == {"results.csv", "summary.json",
                                                          "results.html"}
    assert files("no-page", "--no-html") == {"results.csv", "summary.json", *PNGS}
    text = (tmp_path / "page-only" / "results.html").read_text(encoding="utf-8")
    assert "the run ends at 2 s, before the window [10, 40] s starts" in text
    assert '<td class="na">n/a</td>' in text


def test_no_page_without_positions_and_text_is_escaped():
    time_s = np.linspace(0.0, 1.0, 11)
    assert results_page(time_s, {}, {"scenario": "s"}) is None
    columns = {f"plant.{a}": np.zeros(11) for a in "xyz"}
    page = results_page(time_s, columns, {"scenario": "<b>s</b>"},
                        description="</script><script>alert(1)</script>")
    text = page.html()
    assert text.count("</script>") == 3 and "alert(1)</script>" not in text
    assert "<h1>&lt;b&gt;s&lt;/b&gt;</h1>" in text
    plain = Page("t")
    plain.add_html("<p>x</p>")
    with pytest.raises(ValueError, match="dtype"):
        plain.array("a", [1.0], "i4")
    assert plain.array("a", [1.0, float("nan")]) == {"$": "a"}
