"""The run's interactive page, ``results.html``: the paper's figures to zoom, hover and read.

One self-contained file (:mod:`quadcosim.pages`: Plotly's offline bundle and the data
inline, no server, no network) with the scenario's name and description, the run's summary
metrics as tables, the 3-D path against the reference, and the positions, the 3-D tracking
error, the attitudes, the inputs and the disturbances over time, stacked on one time axis:
zooming one zooms all (each y axis fitted to what is in view), and one cursor reads every
curve at the same instant (the hover box lists them) while a marker shows that instant on
the 3-D path. The scenario's events are dotted lines across the time plots.

The page is drawn from the same decimated rows as the PNG figures (:class:`RunPage` keeps
every m-th recorded row, at most :data:`~.figures.MAX_POINTS` per curve): the paper's 40 s
run is drawn from 13,334 points per curve. The page is some 6 MB, of which 4.8 MB are
plotly.js; the data are 32-bit floats (the exact values are in ``results.csv``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quadcosim import signals
from quadcosim.models.metrics import reference_positions
from quadcosim.orchestrator.observers import Decimator
from quadcosim.pages import Page, escape, scene

from .figures import DISTURBANCES, MAX_POINTS

#: Name of the page in the run's folder.
PAGE_NAME = "results.html"

BLUE, RED, GREY, GREEN, ORANGE = "#1f77b4", "#d62728", "#7f7f7f", "#2ca02c", "#ff7f0e"
TORQUE_COLOURS = {"phi": BLUE, "theta": ORANGE, "psi": GREEN}
GREEK = {"phi": "φ", "theta": "θ", "psi": "ψ"}

#: The page's layout: the 3-D path beside the time plots, kept in view while they scroll.
STYLE = """
.plots { display: grid; grid-template-columns: minmax(0, 2fr) minmax(0, 3fr); gap: 1em; }
.scene { position: sticky; top: 0; align-self: start; }
@media (max-width: 1000px) { .plots { grid-template-columns: minmax(0, 1fr); }
                             .scene { position: static; } }
"""

#: Height of one of the stacked time plots, and of the 3-D figure (CSS pixels).
ROW_PX, SCENE_PX = 165, 640


class RunPage(Decimator):
    """Keeps a decimated copy of the columns the page uses; writes it after a complete run.

    The page is written in :meth:`contribute`, once the tracking metrics (an observer before
    this one) are in the summary, so that it shows them.

    Parameters
    ----------
    out_dir : Path
        The run's folder.
    trajectory : Trajectory or None
        The reference (None: the E-SSPC's held references are drawn).
    plant, mpc, hinf : str
        Instance names.
    """

    def __init__(self, out_dir: Path, trajectory=None, plant: str = "plant", mpc: str = "mpc",
                 hinf: str = "hinf"):
        super().__init__(page_columns(plant, mpc, hinf), max_points=MAX_POINTS)
        self.out_dir, self.trajectory = Path(out_dir), trajectory
        self.instances = {"plant": plant, "mpc": mpc, "hinf": hinf}
        self.complete = False
        self.description = ""
        self.files: list[str] = []

    def finished(self, execution, complete: bool) -> None:
        super().finished(execution, complete)
        self.description = execution.scenario.description
        self.complete = complete and not signals.pending()  # interrupted at the end: no page

    def contribute(self, summary: dict) -> None:
        if self.complete:
            page = results_page(self.time, self.columns, summary, self.trajectory,
                                every=self.every, description=self.description,
                                **self.instances)
            if page is not None:
                self.files = [page.write(self.out_dir / PAGE_NAME)]
        summary.setdefault("files", []).extend(self.files)


def page_columns(plant: str = "plant", mpc: str = "mpc", hinf: str = "hinf") -> list[str]:
    """The columns the page draws (those a run did not record are left out of it).

    Parameters
    ----------
    plant, mpc, hinf : str
        Instance names.

    Returns
    -------
    list of str
        ``instance.variable`` names.
    """
    return ([f"{plant}.{a}" for a in ("x", "y", "z", "phi", "theta", "psi")]
            + [f"{mpc}.{a}_ref" for a in ("x", "y", "z", "phi", "theta", "psi")]
            + [f"{hinf}.{a}_d" for a in ("phi", "theta", "psi")] + [f"{mpc}.U1"]
            + [f"{hinf}.tau_{a}" for a in ("phi", "theta", "psi")]
            + [f"{plant}.{d}" for d in DISTURBANCES])


def results_page(time: np.ndarray, columns: dict[str, np.ndarray], summary: dict,
                 trajectory=None, plant: str = "plant", mpc: str = "mpc", hinf: str = "hinf",
                 every: int = 1, description: str = "") -> Page | None:
    """The page of a run (module docstring).

    Parameters
    ----------
    time, columns : arrays
        The (decimated) results table: s, and ``instance.variable`` columns in SI units,
        angles in rad.
    summary : dict
        The run's summary (``summary.json``): scenario, events, run statistics and the
        tracking metrics, when it has them.
    trajectory : Trajectory, optional
        The reference, evaluated at ``time``; without it the E-SSPC's held references
        ``mpc.x_ref`` … are drawn.
    plant, mpc, hinf : str
        Instance names.
    every : int
        The table holds every ``every``-th recorded row (said on the page).
    description : str
        The scenario's description (shown under its name).

    Returns
    -------
    Page or None
        None when the positions were not recorded (nothing to draw).
    """
    def col(instance: str, name: str):
        return columns.get(f"{instance}.{name}")

    position = [col(plant, a) for a in "xyz"]
    if any(p is None for p in position) or time.size == 0:
        return None
    page = Page(f"{summary.get('scenario', 'run')} — quadcosim results", style=STYLE)
    t = page.array("time", time, "f8")
    pos = [page.array(f"plant.{a}", p) for a, p in zip("xyz", position)]
    if trajectory is not None:
        ref_values = reference_positions(trajectory, time).T
        ref_label = "reference"
    else:
        ref_values = [col(mpc, f"{a}_ref") for a in "xyz"]
        ref_values = None if any(r is None for r in ref_values) else np.array(ref_values)
        ref_label = "E-SSPC reference (held)"
    ref = None if ref_values is None else \
        [page.array(f"ref.{a}", r) for a, r in zip("xyz", ref_values)]

    page.add_html(_header(summary, description, time, every))
    page.add_html(_metrics_html(summary.get("metrics"), summary.get("metrics_skipped")))
    page.add_html('<div class="plots"><div class="scene">')
    page.figure("path3d", _scene_traces(t, pos, ref, ref_label, position), _scene_layout(),
                SCENE_PX)
    page.add_html('</div><div class="series">')

    rows: list[tuple[str, list[dict]]] = []
    for i, a in enumerate("xyz"):
        traces = [] if ref is None else [_line(t, ref[i], f"{a} {ref_label}", RED, "dash")]
        rows.append((f"{a} (m)", [*traces, _line(t, pos[i], a, BLUE)]))
    if ref_values is not None:
        error = np.sqrt(sum((p - r) ** 2 for p, r in zip(position, ref_values)))
        rows.append(("3-D error (m)", [_line(t, page.array("error", error), "|p − p_ref|",
                                             BLUE)]))
    for name in ("phi", "theta", "psi"):
        actual = col(plant, name)
        if actual is None:
            continue
        traces = []
        held, filtered = col(mpc, f"{name}_ref"), col(hinf, f"{name}_d")
        if held is not None:
            traces.append(_line(t, page.array(f"mpc.{name}_ref", held),
                                f"{GREEK[name]}_ref (E-SSPC, held)", GREY, width=1))
        if filtered is not None:
            traces.append(_line(t, page.array(f"hinf.{name}_d", filtered),
                                f"{GREEK[name]}_d (H∞ filtered)", RED, "dash"))
        traces.append(_line(t, page.array(f"plant.{name}", actual), GREEK[name], BLUE))
        rows.append((f"{GREEK[name]} (rad)", traces))
    thrust = col(mpc, "U1")
    if thrust is not None:
        rows.append(("U1 (N)", [_line(t, page.array("mpc.U1", thrust), "U1 thrust", BLUE)]))
    torques = [_line(t, page.array(f"hinf.tau_{a}", values), f"τ_{GREEK[a]}", TORQUE_COLOURS[a])
               for a in ("phi", "theta", "psi")
               if (values := col(hinf, f"tau_{a}")) is not None]
    if torques:
        rows.append(("torque (N·m)", torques))
    disturbances = []
    for i, name in enumerate(DISTURBANCES):
        values = col(plant, name)
        if values is not None and np.any(values):
            unit = "N" if name.startswith("dist_f") else "N·m"
            disturbances.append(_line(t, page.array(f"plant.{name}", values),
                                      f"{name} ({unit})", _palette(i), shape="hv"))
    if disturbances:
        rows.append(("disturbance (N·m, N)", disturbances))
    page.figure("series", *_stack(rows, summary.get("events", []), time),
                ROW_PX * len(rows) + 110, autoscale_y=True)
    page.add_html("</div></div>")
    page.cursor("series", "path3d", 3, "time", ("plant.x", "plant.y", "plant.z"))
    page.add_html('<p class="note">Drag to zoom (one time axis for all the time plots; '
                  'double-click to reset); the pointer reads every curve at one instant and '
                  'marks it on the 3-D path; click a legend entry to hide its curve. '
                  'Exact values: results.csv.</p>')
    return page


def _palette(i: int) -> str:
    return ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")[i % 6]


def _line(t, y, name: str, colour: str, dash: str = "solid", width: float = 1.5,
          shape: str = "linear") -> dict:
    """A time-series trace (hover: the name and the value)."""
    return {"type": "scatter", "mode": "lines", "x": t, "y": y, "name": name,
            "line": {"color": colour, "dash": dash, "width": width, "shape": shape},
            "hovertemplate": "%{y:.6g}"}


def _scene_traces(t, pos, ref, ref_label: str, position) -> list[dict]:
    hover = ("t = %{customdata:.3f} s<br>x = %{x:.4f} m<br>y = %{y:.4f} m<br>"
             "z = %{z:.4f} m")
    traces = []
    if ref is not None:
        traces.append({"type": "scatter3d", "mode": "lines", "x": ref[0], "y": ref[1],
                       "z": ref[2], "name": ref_label, "customdata": t,
                       "line": {"color": RED, "width": 3, "dash": "dash"},
                       "hovertemplate": hover + f"<extra>{ref_label}</extra>"})
    else:  # keep the cursor's trace index: an empty reference
        traces.append({"type": "scatter3d", "mode": "lines", "x": [], "y": [], "z": [],
                       "name": "no reference", "showlegend": False})
    start = [float(p[0]) for p in position]
    traces += [
        {"type": "scatter3d", "mode": "lines", "x": pos[0], "y": pos[1], "z": pos[2],
         "name": "quadrotor", "customdata": t, "line": {"color": BLUE, "width": 4},
         "hovertemplate": hover + "<extra>quadrotor</extra>"},
        {"type": "scatter3d", "mode": "markers", "x": [start[0]], "y": [start[1]],
         "z": [start[2]], "name": "start", "marker": {"color": "black", "size": 4},
         "hovertemplate": "start<br>x = %{x:.4f} m<br>y = %{y:.4f} m<br>z = %{z:.4f} m"
                          "<extra></extra>"},
        {"type": "scatter3d", "mode": "markers", "x": [start[0]], "y": [start[1]],
         "z": [start[2]], "name": "cursor (hover the time plots)",
         "marker": {"color": ORANGE, "size": 6, "symbol": "diamond"},
         "hovertemplate": "x = %{x:.4f} m<br>y = %{y:.4f} m<br>z = %{z:.4f} m<extra></extra>"},
    ]
    return traces


def _scene_layout() -> dict:
    return {"title": {"text": "Path in 3-D (paper Fig. 2)"},
            "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
            "legend": {"x": 0, "y": 1, "bgcolor": "rgba(255,255,255,0.7)"},
            "scene": scene(),
            "uirevision": "keep"}


def _stack(rows: list[tuple[str, list[dict]]], events: list[dict], time: np.ndarray):
    """Traces and layout of the stacked time plots: one x axis, one y axis per row, one
    legend per row; the hover reads every row at the pointer's instant."""
    n = len(rows)
    gap = 0.25 / n
    height = (1 - gap * (n - 1)) / n
    data, layout = [], {
        "title": {"text": "Positions (Fig. 3), attitudes (Fig. 4), inputs and disturbances"},
        "hovermode": "x unified", "hoversubplots": "axis", "showlegend": True,
        "margin": {"l": 70, "r": 230, "t": 50, "b": 50},
        "xaxis": {"title": {"text": "time (s)"}, "anchor": f"y{n}" if n > 1 else "y",
                  "showspikes": True, "spikemode": "across", "spikesnap": "cursor",
                  "spikethickness": 1, "spikecolor": "#444", "spikedash": "solid",
                  "hoverformat": ".4f", "range": [float(time[0]), float(time[-1])],
                  "showgrid": True},
        "uirevision": "keep", "shapes": [], "annotations": [],
    }
    for i, (label, traces) in enumerate(rows):
        top = 1 - i * (height + gap)
        axis, legend = ("yaxis" if i == 0 else f"yaxis{i + 1}"), \
            ("legend" if i == 0 else f"legend{i + 1}")
        layout[axis] = {"title": {"text": label}, "domain": [top - height, top],
                        "anchor": "x", "zeroline": False, "automargin": True}
        layout[legend] = {"x": 1.01, "xanchor": "left", "y": top, "yanchor": "top",
                          "font": {"size": 11}, "tracegroupgap": 0}
        for trace in traces:
            data.append({**trace, "xaxis": "x", "yaxis": "y" if i == 0 else f"y{i + 1}",
                         "legend": legend})
    for event in events:
        at = event.get("time_s")
        if at is None or not math.isfinite(at) or not time[0] <= at <= time[-1]:
            continue
        layout["shapes"].append({"type": "line", "xref": "x", "yref": "paper", "x0": at,
                                 "x1": at, "y0": 0, "y1": 1,
                                 "line": {"color": "#999", "width": 1, "dash": "dot"}})
        value = "" if event.get("value") is None else f" {event['value']:g}"
        layout["annotations"].append({"xref": "x", "yref": "paper", "x": at, "y": 1,
                                      "yanchor": "bottom", "showarrow": False,
                                      "font": {"size": 10, "color": "#555"},
                                      "text": f"{event['variable']} {event['action']}{value}"})
    return data, layout


def _header(summary: dict, description: str, time: np.ndarray, every: int) -> str:
    stats = summary.get("run", {})
    parts = [f"<h1>{escape(summary.get('scenario', 'run'))}</h1>"]
    if description:
        parts.append(f"<p>{escape(description)}</p>")
    meta = [f"file {escape(summary.get('file', '?'))}"]
    if summary.get("overrides"):
        meta.append("--set " + escape(" ".join(summary["overrides"])))
    if summary.get("algorithm"):
        meta.append(f"{escape(summary['algorithm'])}, order "
                    f"{escape(' → '.join(summary.get('order', [])))}")
    if stats.get("simulated_time_s") is not None:
        line = f"{stats['simulated_time_s']:g} s simulated"
        if stats.get("loop_time_s"):
            line += (f" in {stats['loop_time_s']:.2f} s (real-time factor "
                     f"{stats['real_time_factor']:.1f})")
        meta.append(line)
    which = "every recorded row" if every == 1 else \
        f"every {every}{_ordinal(every)} recorded row"
    meta.append(f"drawn from {which}: {time.size:,} points per curve")
    parts.append(f'<p class="meta">{" · ".join(meta)}</p>')
    return "\n".join(parts)


def _ordinal(n: int) -> str:
    return {1: "st", 2: "nd", 3: "rd"}.get(n % 10 if n % 100 not in (11, 12, 13) else 0, "th")


def _cell(value, fmt: str) -> str:
    if value is None:
        return '<td class="na">n/a</td>'
    if isinstance(value, float) and not math.isfinite(value):
        return f'<td class="na">{value}</td>'
    return f"<td>{format(value, fmt)}</td>"


#: Labels (with units) of the summary's metric keys; an unknown key is shown as it is.
LABELS = {
    "rmse_3d_m": "RMSE 3-D (m)", "max_3d_m": "max 3-D (m)", "rmse_x_m": "RMSE x (m)",
    "max_x_m": "max x (m)", "rmse_y_m": "RMSE y (m)", "max_y_m": "max y (m)",
    "rmse_z_m": "RMSE z (m)", "max_z_m": "max z (m)", "final_error_m": "final error (m)",
    "max_abs_error_after_2s_rad": "max |error| after 2 s (rad)",
    "steady_state_error_phi_rad": "steady state φ (rad)",
    "steady_state_error_theta_rad": "steady state θ (rad)",
    "steady_state_error_psi_rad": "steady state ψ (rad)",
    "integral_U1_squared_N2s": "∫U1² dt (N²·s)",
    "integral_tau_squared_N2m2s": "∫|τ|² dt (N²·m²·s)",
}
RESPONSE_COLUMNS = (("start_s", "step at (s)", "g"), ("value", "value (N·m, N)", "g"),
                    ("peak_deg", "peak (deg)", ".3f"), ("peak_rad", "peak (rad)", ".4g"),
                    ("time_of_peak_s", "time to peak (s)", ".3f"),
                    ("time_within_tolerance_s", "back within tolerance (s)", ".3f"),
                    ("settling_time_2pct_s", "2 % settling (s)", ".3f"),
                    ("steady_state_error_rad", "steady-state error (rad)", ".2e"))


def _group_table(group: dict) -> str:
    keys = [k for k, v in group.items() if k not in ("unavailable", "window_s")
            and (v is None or isinstance(v, (int, float)))]
    head = "".join(f"<th>{escape(LABELS.get(k, k))}</th>" for k in keys)
    cells = "".join(_cell(group[k], ".4g") for k in keys)
    return f"<table><tr>{head}</tr><tr>{cells}</tr></table>"


def _metrics_html(metrics: dict | None, skipped: str | None) -> str:
    """The summary's tracking metrics as tables (n/a with the reason where unavailable)."""
    if not metrics:
        return f'<p class="note">No tracking metrics: {escape(skipped or "none")}.</p>'
    parts, notes = ["<h2>Tracking metrics</h2>"], []
    position = metrics.get("position", {})
    if position:
        window = position.get("window_s")
        over = f" over [{window[0]:g}, {window[1]:g}] s" if window else ""
        parts.append(f"<h3>Position{over}</h3>{_group_table(position)}")
        if "unavailable" in position:
            notes.append(f"position: {position['unavailable']}")
    responses = metrics.get("disturbance_responses", [])
    if responses:
        head = "".join(f"<th>{escape(label)}</th>" for _, label, _ in RESPONSE_COLUMNS)
        rows = []
        for r in responses:
            cells = "".join(_cell(r.get(key), fmt) for key, _, fmt in RESPONSE_COLUMNS)
            rows.append(f"<tr><td>{escape(r.get('channel', '?'))} ({escape(r.get('axis', '?'))})"
                        f"</td>{cells}</tr>")
            if "unavailable" in r:
                notes.append(f"{r.get('axis')} response: {r['unavailable']}")
        parts.append("<h3>Disturbance responses (attitude error)</h3>"
                     f"<table><tr><th>disturbance</th>{head}</tr>{''.join(rows)}</table>")
    for name in ("attitude", "effort"):
        group = metrics.get(name)
        if group:
            parts.append(f"<h3>{name.capitalize()}</h3>{_group_table(group)}")
            if "unavailable" in group:
                notes.append(f"{name}: {group['unavailable']}")
    if notes:
        parts.append("<p class=\"note\">n/a: " + "<br>".join(escape(n) for n in notes) + "</p>")
    return "\n".join(parts)


def write_results_page(out_dir: Path, time: np.ndarray, columns: dict[str, np.ndarray],
                       summary: dict, trajectory=None, plant: str = "plant", mpc: str = "mpc",
                       hinf: str = "hinf", every: int = 1,
                       description: str = "") -> list[str]:
    """Write ``results.html`` of a results table (a run's, or one read back from its files).

    Parameters
    ----------
    out_dir : Path
        Folder of the page.
    time, columns, summary, trajectory, plant, mpc, hinf, every, description
        As for :func:`results_page`.

    Returns
    -------
    list of str
        ``["results.html"]``, or [] when the positions were not recorded.
    """
    page = results_page(time, columns, summary, trajectory, plant, mpc, hinf, every,
                        description)
    return [] if page is None else [page.write(Path(out_dir) / PAGE_NAME)]


__all__ = ["PAGE_NAME", "RunPage", "page_columns", "results_page", "write_results_page"]
