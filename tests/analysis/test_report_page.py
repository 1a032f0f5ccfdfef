"""``quadcosim report --format html``: the report's PNG figures plus interactive pole maps
(z-plane of the E-SSPC loops, s-plane of the attitude loop), one offline file, checked in
headless Chromium (tests/browser.py): no console error, both maps drawn with every pole of
report.json, a hover gives a pole's value; a screenshot in the test's folder. The notebook
view (``Report.html()``, ``_repr_html_``) stays the light static page."""

from __future__ import annotations

import json

from quadcosim.cli import main

from ..browser import open_page


def test_report_page_in_chromium(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out), "--format", "html", "--no-progress"]) == 0
    capsys.readouterr()
    data = json.loads((out / "report.json").read_text())
    text = (out / "report.html").read_text(encoding="utf-8")
    assert text.count("src='data:image/png;base64,") == 9  # the PNG figures stay
    assert text.count('id="esspc-poles"') == 1 and text.count('id="attitude-poles"') == 1
    loops = [*data["esspc"]["loops"].values(), *data["loops_as_closed"]["loops"].values()]
    esspc_poles = sum(len(loop["poles"]) for loop in loops)
    attitude_poles = sum(len(case["poles"]) for case in data["attitude"]["cases"])

    def interact(page, loaded):
        loaded.extra["poles"] = page.evaluate(
            "() => ['esspc-poles', 'attitude-poles'].map((id) => document.getElementById(id)"
            ".data.filter((t) => t.mode === 'markers').reduce((n, t) => n + t.x.length, 0))")
        page.evaluate("() => document.getElementById('esspc-poles').scrollIntoView()")
        point = page.locator("#esspc-poles .scatterlayer .point").first
        point.hover(force=True)
        page.wait_for_function("() => document.querySelector('#esspc-poles .hoverlayer')"
                               ".textContent.includes('z = ')", timeout=10_000)
        loaded.extra["hover"] = page.evaluate(
            "() => document.querySelector('#esspc-poles .hoverlayer').textContent")
        page.locator("#esspc-poles").screenshot(path=str(tmp_path / "esspc_poles.png"))

    loaded = open_page(out / "report.html", tmp_path, "report", actions=interact)
    print(f"report.html: {(out / 'report.html').stat().st_size} bytes, {loaded.load_s:.2f} s "
          f"to drawn, screenshot {loaded.screenshot}")
    assert loaded.errors == [], loaded.errors
    assert loaded.requests == []
    assert loaded.drawn["rendered"] == "2" and loaded.drawn["error"] is None
    assert loaded.extra["poles"] == [esspc_poles, attitude_poles]
    assert "|z| = " in loaded.extra["hover"] and "loop" in loaded.extra["hover"]
    assert loaded.screenshot.stat().st_size > 50_000
