"""Interactive pages as files: one self-contained HTML file each, opened with no server.

A :class:`Page` is HTML text (headings, tables) and Plotly figures, written as one file that
holds Plotly's offline bundle (plotly.js, from the ``plotly`` package) and the data inline:
it opens in any browser from the file, with no server and no network, and loads nothing
else. A figure is plain dicts in Plotly's JSON schema (``data`` and ``layout``) whose data
arrays may be references to the page's table of arrays (:meth:`Page.array`), so that a
column drawn in several traces — the time of every curve, a position shown in 3-D and over
time — is stored once, base64-encoded: time in 64-bit floats, values in 32-bit floats by
default (7 significant digits: the page is for looking, the results table holds the exact
values). A *time cursor* (:meth:`Page.cursor`) moves a marker of one figure to the instant
the pointer hovers in another; a click on a point can show its text (:meth:`Page.on_click`:
the command that re-runs a campaign's sample).

Every interactive page quadcosim writes goes through :meth:`Page.write`, as every PNG goes
through :func:`quadcosim.figures.save_figure`.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from .fileio import write_bytes_atomic

#: Plotly's configuration of every figure: no logo, the PNG download at twice the size.
CONFIG = {"displaylogo": False, "responsive": True,
          "toImageButtonOptions": {"format": "png", "scale": 2}}

#: The page's style: one column, system fonts, readable tables.
STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "Liberation Sans",
       sans-serif; margin: 1.2em auto; max-width: 1700px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.4em; }
p.meta { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.4em 0 0.8em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
th { background: #f3f3f3; } td:first-child, th:first-child { text-align: left; }
td.na { color: #a33; } .note { color: #555; font-size: 0.85em; }
.figure { width: 100%; margin: 0.4em 0; }
pre, code { white-space: pre-wrap; overflow-wrap: anywhere; font-size: 0.85em; }
"""

#: The page's script: decode the arrays, draw the figures, link the cursors, and say when
#: all is drawn (``document.body.dataset.rendered``: the number of figures; a test reads it).
SCRIPT = """
(function () {
  const spec = JSON.parse(document.getElementById("quadcosim-data").textContent);
  const arrays = {};
  for (const [name, a] of Object.entries(spec.arrays)) {
    const s = atob(a.b), u = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
    arrays[name] = a.t === "f4" ? new Float32Array(u.buffer) : new Float64Array(u.buffer);
  }
  const resolve = (v) => {
    if (Array.isArray(v)) return v.map(resolve);
    if (v && typeof v === "object") {
      if (Object.keys(v).length === 1 && "$" in v) return arrays[v["$"]];
      const o = {};
      for (const [k, x] of Object.entries(v)) o[k] = resolve(x);
      return o;
    }
    return v;
  };
  const bisect = (t, x) => {  // index of the element of the sorted t nearest to x
    let lo = 0, hi = t.length - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (t[mid] <= x) lo = mid; else hi = mid; }
    return Math.abs(t[hi] - x) < Math.abs(t[lo] - x) ? hi : lo;
  };
  // a zoom of the x axis fits each y axis to the data in view (Plotly's own autorange
  // spans the whole run); a double-click resets them; a y axis the user zoomed stays
  const autoscale = (gd) => gd.on("plotly_relayout", (ev) => {
    const keys = Object.keys(ev);
    if (!keys.some((k) => k.startsWith("xaxis"))) return;
    const reset = ev["xaxis.autorange"] === true, view = gd._fullLayout.xaxis.range;
    const ranges = {};
    for (const tr of gd.data) {
      if (!tr.x || !tr.y || !tr.x.length || tr.visible === "legendonly") continue;
      const axis = "yaxis" + (tr.yaxis && tr.yaxis !== "y" ? tr.yaxis.slice(1) : "");
      if (keys.some((k) => k.startsWith(axis + "."))) continue;
      const i0 = Math.max(0, bisect(tr.x, view[0]) - 1);
      const i1 = Math.min(tr.x.length - 1, bisect(tr.x, view[1]) + 1);
      let lo = Infinity, hi = -Infinity;
      for (let i = i0; i <= i1; i++) { const v = tr.y[i]; if (v < lo) lo = v; if (v > hi) hi = v; }
      if (!(lo <= hi)) continue;
      const r = ranges[axis] || [Infinity, -Infinity];
      ranges[axis] = [Math.min(r[0], lo), Math.max(r[1], hi)];
    }
    const update = {};
    for (const [axis, [lo, hi]] of Object.entries(ranges)) {
      const pad = 0.06 * (hi - lo) || 0.06 * Math.abs(hi) || 1;
      if (reset) update[axis + ".autorange"] = true;
      else update[axis + ".range"] = [lo - pad, hi + pad];
    }
    if (Object.keys(update).length) Plotly.relayout(gd, update);
  });
  const drawn = spec.figures.map((f) => {
    const gd = document.getElementById(f.id);
    return Plotly.newPlot(gd, resolve(f.data), f.layout, f.config).then(() => {
      if (f.autoscale_y) autoscale(gd);
    });
  });
  Promise.all(drawn).then(() => {
    for (const c of spec.cursors) {
      const source = document.getElementById(c.source), target = document.getElementById(c.target);
      const t = arrays[c.t], xyz = c.xyz.map((n) => arrays[n]);
      let pending = null;
      source.on("plotly_hover", (ev) => {
        if (!ev.points.length) return;
        const i = bisect(t, ev.points[0].x);
        if (pending === null) requestAnimationFrame(() => {
          const k = pending; pending = null;
          Plotly.restyle(target, {x: [[xyz[0][k]]], y: [[xyz[1][k]]], z: [[xyz[2][k]]],
                                  name: c.label + " t = " + t[k].toFixed(3) + " s"}, [c.trace]);
        });
        pending = i;
      });
    }
    for (const c of spec.clicks) {
      const target = document.getElementById(c.target);
      document.getElementById(c.source).on("plotly_click", (ev) => {
        const d = ev.points.length ? ev.points[0].customdata : undefined;
        if (d !== undefined) target.textContent = Array.isArray(d) ? d[c.index] : d;
      });
    }
    document.body.dataset.renderedMs = performance.now().toFixed(0);
    document.body.dataset.rendered = String(spec.figures.length);
  }).catch((e) => { document.body.dataset.error = String(e); throw e; });
})();
"""


def plotly_bundle() -> tuple[str, str]:
    """Plotly's offline bundle and its version.

    Returns
    -------
    js : str
        plotly.min.js as shipped in the ``plotly`` Python package.
    version : str
        plotly.js's version (e.g. ``4.1.1``).
    """
    from plotly.offline import get_plotlyjs, get_plotlyjs_version

    return get_plotlyjs(), get_plotlyjs_version()


def _script_json(obj) -> str:
    """JSON text safe inside a ``<script>`` element (no ``</script>``, no ``<!--``)."""
    return json.dumps(obj, allow_nan=False, separators=(",", ":")).replace("<", "\\u003c")


class Page:
    """One self-contained interactive page (module docstring).

    Parameters
    ----------
    title : str
        The page's title (plain text).
    style : str
        CSS added to :data:`STYLE`.
    """

    def __init__(self, title: str, style: str = ""):
        self.title, self.style = title, style
        self._body: list[str] = []
        self._arrays: dict[str, dict] = {}
        self._figures: list[dict] = []
        self._cursors: list[dict] = []
        self._clicks: list[dict] = []

    def add_html(self, text: str) -> None:
        """Append HTML to the page's body (the caller escapes its text: :func:`html.escape`).

        Parameters
        ----------
        text : str
            An HTML fragment.
        """
        self._body.append(text)

    def array(self, name: str, values, dtype: str = "f4") -> dict:
        """Store an array once and return a reference to use in any trace.

        Parameters
        ----------
        name : str
            Its key in the page (storing the same name again replaces it).
        values : array_like of float
            The values (any unit; NaN is a gap in a curve).
        dtype : str
            ``f4`` (32-bit floats, 7 significant digits; default) or ``f8`` (64-bit: times).

        Returns
        -------
        dict
            ``{"$": name}``, which the page replaces by the decoded array.
        """
        if dtype not in ("f4", "f8"):
            raise ValueError(f"dtype must be 'f4' or 'f8', not {dtype!r}")
        data = np.ascontiguousarray(values, dtype="<" + dtype).tobytes()
        self._arrays[name] = {"t": dtype, "b": base64.b64encode(data).decode("ascii")}
        return {"$": name}

    def figure(self, fig_id: str, data: list[dict], layout: dict, height_px: int,
               autoscale_y: bool = False) -> None:
        """Append a Plotly figure.

        Parameters
        ----------
        fig_id : str
            The element's id (letters, digits, ``-``), unique in the page.
        data : list of dict
            Plotly traces; any array may be a reference from :meth:`array`.
        layout : dict
            Plotly's layout.
        height_px : int
            The figure's height (CSS pixels); its width follows the window.
        autoscale_y : bool
            When the x axis (``xaxis``, shared by the traces, sorted x) is zoomed, fit each y
            axis to the data in view.
        """
        layout = {"height": height_px, **layout}
        self._figures.append({"id": fig_id, "data": data, "layout": layout, "config": CONFIG,
                              "autoscale_y": autoscale_y})
        self._body.append(f'<div class="figure" id="{html.escape(fig_id)}" '
                          f'style="height: {int(height_px)}px"></div>')

    def cursor(self, source: str, target: str, trace: int, time: str, xyz: tuple[str, str, str],
               label: str = "cursor") -> None:
        """Move a marker of one figure to the instant hovered in another.

        Parameters
        ----------
        source : str
            Id of the figure whose x axis is the time (s).
        target : str
            Id of the figure with the marker (a 3-D scene).
        trace : int
            Index of the marker's trace in ``target``.
        time : str
            Name of the time array (s, sorted).
        xyz : tuple of str
            Names of the arrays of the marker's three coordinates, one value per time.
        label : str
            The marker's legend text, followed by the instant.
        """
        self._cursors.append({"source": source, "target": target, "trace": trace, "t": time,
                              "xyz": list(xyz), "label": label})

    def on_click(self, source: str, target: str, index: int = 0) -> None:
        """Show a clicked point's ``customdata`` (or its item ``index``) in an element.

        Parameters
        ----------
        source : str
            Id of the figure.
        target : str
            Id of the element whose text becomes the clicked point's.
        index : int
            Item of a point's ``customdata`` list to show.
        """
        self._clicks.append({"source": source, "target": target, "index": index})

    def html(self) -> str:
        """The whole page as HTML text.

        Returns
        -------
        str
            A complete HTML document with the bundle, the data and the script inline.
        """
        js, version = plotly_bundle()
        spec = {"arrays": self._arrays, "figures": self._figures, "cursors": self._cursors,
                "clicks": self._clicks}
        return "\n".join([
            "<!DOCTYPE html>",
            '<html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{html.escape(self.title)}</title>",
            f"<style>{STYLE}{self.style}</style>",
            f"<!-- plotly.js {html.escape(version)}, inline: this file needs no network -->",
            f'<script type="text/javascript">{js}</script>',
            "</head><body>",
            *self._body,
            '<noscript><p>The plots of this page need JavaScript.</p></noscript>',
            f'<script type="application/json" id="quadcosim-data">{_script_json(spec)}</script>',
            f"<script>{SCRIPT}</script>",
            "</body></html>",
            "",
        ])

    def write(self, path: Path) -> str:
        """Write the page atomically and return the file name.

        Parameters
        ----------
        path : Path
            The ``.html`` file.

        Returns
        -------
        str
            Its name.
        """
        write_bytes_atomic(path, self.html().encode("utf-8"))
        return Path(path).name


def scene(x: str = "x (m)", y: str = "y (m)", z: str = "z (m)",
          aspectmode: str = "cube") -> dict:
    """A 3-D scene's layout with shaded walls (depth is easier to read) and titled axes.

    Parameters
    ----------
    x, y, z : str
        The axes' titles, with their units.
    aspectmode : str
        Plotly's ``scene.aspectmode`` (``cube``: equal lengths on screen).

    Returns
    -------
    dict
        ``layout.scene``.
    """
    def axis(title: str) -> dict:
        return {"title": {"text": title}, "showbackground": True, "backgroundcolor": "#eef2f8",
                "gridcolor": "white", "zerolinecolor": "#c8d0dc"}

    # the camera a little further than Plotly's default (1.25, 1.25, 1.25), so that the
    # axes' labels stay inside the figure
    return {"xaxis": axis(x), "yaxis": axis(y), "zaxis": axis(z), "aspectmode": aspectmode,
            "camera": {"eye": {"x": 1.5, "y": 1.5, "z": 1.05}}}


def escape(value) -> str:
    """``value`` as text for HTML (:func:`html.escape` of ``str(value)``).

    Parameters
    ----------
    value : object
        Anything with a text form.

    Returns
    -------
    str
    """
    return html.escape(str(value))


__all__ = ["CONFIG", "Page", "escape", "plotly_bundle", "scene"]
