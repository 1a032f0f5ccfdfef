"""The campaign's interactive page, campaign.html, beside its PNG plots: one offline file, in
headless Chromium (tests/browser.py) with no console error and every figure drawn; hovering
the envelope reads every row; clicking a sample's point shows the command that re-runs it.
A screenshot in the test's folder."""

from __future__ import annotations

import json
import shlex

from quadcosim.cli import main

from ..browser import open_page


def test_campaign_page_in_chromium(tmp_path, short_scenario, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--scenario", str(short_scenario), "--samples", "6", "--seed", "9",
                 "--param", "plant.Izz=uniform(relative=0.2)",
                 "--param", "events[0].value=uniform(low=0.25,high=0.75)",
                 "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    summary = json.loads((out / "campaign.json").read_text())
    assert {"metrics.png", "metrics_vs_parameters.png", "trajectory_envelope.png",
            "campaign.html"} <= set(summary["files"])
    text = (out / "campaign.html").read_text(encoding="utf-8")
    assert "<h1>short</h1>" in text and "6 ok, 0 failed" in text
    assert (out / "campaign.html").stat().st_size < 6e6

    def interact(page, loaded):
        page.evaluate("() => document.getElementById('envelope').scrollIntoView()")
        top_row = page.locator("#envelope .nsewdrag").first  # the x row's drag-and-hover area
        top_row.hover(force=True)
        box = top_row.bounding_box()
        page.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + 0.5 * box["height"], steps=4)
        page.wait_for_function("() => document.querySelector('#envelope .hoverlayer')"
                               ".textContent.includes('median')", timeout=10_000)
        loaded.extra["hover"] = page.evaluate(
            "() => document.querySelector('#envelope .hoverlayer').textContent")
        page.locator("#scatter .scatterlayer .point").first.click(force=True)
        page.wait_for_function("() => document.getElementById('rerun').textContent"
                               ".startsWith('quadcosim run')", timeout=10_000)
        loaded.extra["rerun"] = page.locator("#rerun").text_content()

    loaded = open_page(out / "campaign.html", tmp_path, "campaign", actions=interact)
    print(f"campaign.html: {loaded.load_s:.2f} s to drawn, {loaded.drawn}, "
          f"screenshot {loaded.screenshot}")
    assert loaded.errors == [], loaded.errors
    assert loaded.requests == []
    drawn = loaded.drawn
    assert drawn["error"] is None and drawn["rendered"] == "4"
    assert set(drawn["traces"]) == {"distributions", "scatter", "envelope", "paths3d"}
    assert drawn["gl_canvases"] >= 1 and drawn["lines"] > 20
    for name in ("median x (m)", "p95 y − median (m)", "max 3-D error (m)"):
        assert name in loaded.extra["hover"], (name, loaded.extra["hover"])
    argv = shlex.split(loaded.extra["rerun"])
    assert argv[:3] == ["quadcosim", "run", str(short_scenario)]
    assert argv[-2] == "--out" and argv[-1].startswith("results/short-sample-")
    assert loaded.screenshot.stat().st_size > 50_000
