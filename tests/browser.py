"""The interactive pages in a real browser: headless Chromium (Debian's ``chromium``).

:func:`open_page` starts ``chromium`` (``make test`` installs it when it is missing)
through Playwright's Python package, which drives an existing Chromium over the DevTools
protocol and downloads no browser of its own. It loads one HTML file with every request
that is not the file itself refused (a page that needs the network fails), waits until the
page says its plots are drawn (``document.body.dataset.rendered``, set by
:mod:`quadcosim.pages` once every ``Plotly.newPlot`` has resolved), and returns the console
messages, the page errors, the refused requests, what is drawn, the load time, and a
screenshot of the whole page. A machine without Chromium fails here: never a skip.
"""

from __future__ import annotations

import io
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

#: The browser: Debian's Chromium, ``chromium`` on the PATH (QUADCOSIM_CHROMIUM overrides).
CHROMIUM = Path(os.environ.get("QUADCOSIM_CHROMIUM")
                or shutil.which("chromium") or "/usr/bin/chromium")
#: Its flags: headless, no sandbox (root in CI), no GPU, nothing phoned home.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]
#: Longest wait for a page's plots (ms).
TIMEOUT_MS = 60_000

#: What is drawn, read in the page: plot containers, their SVG layers, the drawn line paths
#: with a non-empty path, the WebGL canvases of the 3-D scenes, and the traces per figure.
DRAWN = """() => {
  const plots = [...document.querySelectorAll(".js-plotly-plot")];
  const lines = [...document.querySelectorAll(".scatterlayer .js-line")]
    .filter((p) => (p.getAttribute("d") || "").length > 10);
  return {
    plots: plots.length,
    svg: document.querySelectorAll(".js-plotly-plot svg.main-svg").length,
    lines: lines.length,
    gl_canvases: document.querySelectorAll(".gl-container canvas").length,
    traces: Object.fromEntries(plots.map((p) => [p.id, p.data.length])),
    rendered: document.body.dataset.rendered || null,
    rendered_ms: Number(document.body.dataset.renderedMs || NaN),
    error: document.body.dataset.error || null,
  };
}"""


@dataclass
class Loaded:
    """What loading a page gave.

    Attributes
    ----------
    console : list of (str, str)
        Console messages (type, text).
    errors : list of str
        Console errors and uncaught page errors.
    requests : list of str
        Requests the page made that were not to its own file (refused).
    drawn : dict
        :data:`DRAWN`'s counts, plotly's traces per figure and the page's own render time
        (``rendered_ms``, from navigation start).
    load_s : float
        Wall time from the navigation to the plots drawn (s).
    screenshot : Path
        The whole page as PNG.
    page_size : tuple of int
        The page's width and height (CSS pixels).
    """

    console: list = field(default_factory=list)
    errors: list = field(default_factory=list)
    requests: list = field(default_factory=list)
    drawn: dict = field(default_factory=dict)
    load_s: float = 0.0
    screenshot: Path | None = None
    page_size: tuple = (0, 0)
    extra: dict = field(default_factory=dict)


def colour_fraction(png: bytes, rgb: tuple[int, int, int], tolerance: int = 40) -> float:
    """The fraction of a PNG's pixels within ``tolerance`` of a colour (a curve drawn in it).

    Parameters
    ----------
    png : bytes
        A PNG image.
    rgb : tuple of int
        The colour (0–255 each).
    tolerance : int
        Largest difference per channel.

    Returns
    -------
    float
        Between 0 and 1.
    """
    import numpy as np
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    near = np.all(np.abs(pixels - np.array(rgb)) <= tolerance, axis=-1)
    return float(near.mean())


def open_page(path: Path, out_dir: Path, name: str = "page", width: int = 1600,
              height: int = 1000, actions=None) -> Loaded:
    """Load ``path`` in headless Chromium, offline, and take a screenshot.

    Parameters
    ----------
    path : Path
        The HTML file.
    out_dir : Path
        Folder of the screenshot ``<name>.png`` and the browser's profile.
    name : str
        The screenshot's name.
    width, height : int
        The window (CSS pixels).
    actions : callable, optional
        ``actions(page, loaded)`` after the plots are drawn and before the screenshot
        (hover, zoom); it may fill ``loaded.extra``.

    Returns
    -------
    Loaded
    """
    from playwright.sync_api import sync_playwright

    assert CHROMIUM.exists(), (f"{CHROMIUM} not found: the page tests need Debian's chromium "
                               "(make test installs it: apt-get install -y chromium)")
    loaded = Loaded()
    own = Path(path).resolve().as_uri()

    def refuse(route):
        if route.request.url != own:
            loaded.requests.append(route.request.url)
            return route.abort()
        return route.continue_()

    profile = Path(out_dir) / f"{name}-profile"
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(profile), executable_path=str(CHROMIUM), headless=True, args=FLAGS,
            viewport={"width": width, "height": height})
        try:
            context.route("**/*", refuse)
            page = context.new_page()

            def on_console(message):
                loaded.console.append((message.type, message.text))
                if message.type == "error":
                    loaded.errors.append(message.text)

            page.on("console", on_console)
            page.on("pageerror", lambda error: loaded.errors.append(f"pageerror: {error}"))
            page.on("requestfailed", lambda r: r.url != own and loaded.requests.append(r.url))
            start = time.perf_counter()
            page.goto(own, wait_until="load", timeout=TIMEOUT_MS)
            page.wait_for_function("() => document.body.dataset.rendered || "
                                   "document.body.dataset.error", timeout=TIMEOUT_MS)
            loaded.load_s = time.perf_counter() - start
            loaded.drawn = page.evaluate(DRAWN)
            if actions is not None:
                actions(page, loaded)
            loaded.page_size = tuple(page.evaluate(
                "() => [document.documentElement.scrollWidth, "
                "document.documentElement.scrollHeight]"))
            loaded.screenshot = Path(out_dir) / f"{name}.png"
            page.screenshot(path=str(loaded.screenshot), full_page=True)
        finally:
            context.close()
    loaded.requests = sorted(set(loaded.requests))
    return loaded


__all__ = ["CHROMIUM", "FLAGS", "Loaded", "colour_fraction", "open_page"]
