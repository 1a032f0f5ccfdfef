"""The campaign's summary (``campaign.json``), plots and page, from its table and trajectories.

The PNG plots (:func:`write_plots`) and the interactive ``campaign.html``
(:func:`write_campaign_page`, one self-contained file: :mod:`quadcosim.pages`) show the same:
each metric's histogram and ECDF, each metric against each uncertain parameter, and the
envelope of the position trajectories. The page adds what a picture cannot: hovering a
point names its sample and parameter values, clicking it shows the command that re-runs
that sample alone, zooming one time plot zooms the others, and every sample's path is drawn
in 3-D.
"""

from __future__ import annotations

import json
import math
import os
import shlex
from collections import Counter
from pathlib import Path

import numpy as np

from quadcosim.figures import save_figure
from quadcosim.fileio import json_ready, write_json_atomic
from quadcosim.pages import Page, escape, scene

from .files import TRAJECTORIES_NAME, read_trajectories

PERCENTILES = (5, 50, 95)
WORST_PER_METRIC = 3
MAX_SCATTER_METRICS = 6
#: Name of the interactive page in the campaign's folder.
CAMPAIGN_PAGE = "campaign.html"


def rerun_command(plan, row: dict) -> str:
    """``quadcosim run SCENARIO --set ...`` that reproduces one sample as a single run.

    Parameters
    ----------
    plan : Plan
        The campaign's plan (``quadcosim.campaigns.execute.Plan``).
    row : dict
        The sample's table row (its index, key and parameter values).

    Returns
    -------
    str
        A shell-quoted command line: the campaign's overrides, the sample's, its ``--fmus``
        when the campaign chose the flavour, and ``--out results/<campaign>-sample-<index>``.
    """
    from .spec import Sample

    campaign = plan.campaign
    sample = Sample(row["sample"], {p.name: row[p.name] for p in campaign.parameters},
                    row["key"])
    scenario = os.path.relpath(campaign.scenario_path) \
        if not campaign.scenario_path.is_absolute() else str(campaign.scenario_path)
    parts = ["quadcosim", "run", scenario]
    for item in [*campaign.overrides, *campaign.sample_overrides(sample)]:
        parts += ["--set", item]
    if campaign.fmus is not None:
        parts += ["--fmus", campaign.fmus]
    parts += ["--out", f"results/{campaign.name}-sample-{row['sample']}"]
    return shlex.join(parts)


def metric_statistics(values) -> dict:
    """p5, p50, p95, min, max, mean of the finite values, and how many were not finite or
    not measured.

    Parameters
    ----------
    values : sequence of float or None
        One metric over the successful samples (the metric's unit); None where the sample's
        run did not cover the metric's window.

    Returns
    -------
    dict
        ``n``, ``non_finite`` (NaN or infinite, e.g. a settling time never reached) and
        ``unavailable`` (None) counts; ``p5``, ``p50``, ``p95``, ``min``, ``max`` and
        ``mean``, None when no value is finite.
    """
    measured = np.array([v for v in values if v is not None], dtype=float)
    finite = measured[np.isfinite(measured)]
    stats = {"n": int(finite.size), "non_finite": int(measured.size - finite.size),
             "unavailable": len(values) - int(measured.size)}
    if finite.size:
        stats.update({f"p{q}": float(np.percentile(finite, q)) for q in PERCENTILES})
        stats.update(min=float(finite.min()), max=float(finite.max()),
                     mean=float(finite.mean()))
    else:
        stats.update(dict.fromkeys([*(f"p{q}" for q in PERCENTILES), "min", "max", "mean"]))
    return stats


def unavailable_reason(campaign, metric: str, count: int, total: int) -> str:
    """Why ``count`` of ``total`` successful samples have no value of ``metric``.

    Parameters
    ----------
    campaign : Campaign
        Its ``unavailable`` (the reasons known at load).
    metric : str
        The flattened metric name.
    count, total : int
        Samples without the metric, successful samples.

    Returns
    -------
    str
        The reason known at load (the runs do not cover the metric's window), else that
        the run of ``count`` samples did not (a sampled event time moved the step out).
    """
    if metric in campaign.unavailable:
        return campaign.unavailable[metric]
    return (f"the run of {count} of {total} samples does not cover its window (a sampled "
            f"event time outside the run)")


def summarise(plan, result) -> dict:
    """What ``campaign.json`` holds.

    Parameters
    ----------
    plan : Plan
        The campaign's plan.
    result : CampaignResult
        The finished (or resumed) campaign's rows and run statistics.

    Returns
    -------
    dict
        JSON-ready (NaN and infinities as None): the campaign's definition, the flavour of
        the FMUs its samples ran (``fmus``: ``pythonfmu``, ``native``, ``native-fmi3``; also
        in each call's ``run``, so a resumed campaign says which call ran which), counts of
        finished, ok and failed samples, failure reasons, the failed samples and the
        ``WORST_PER_METRIC`` worst of each metric with a command that reruns them,
        :func:`metric_statistics` per metric (with ``unavailable_reason`` when some sample
        has no value: :func:`unavailable_reason`), this call's statistics (``run``) and
        the history of calls (``runs``).
    """
    campaign = plan.campaign
    rows = result.rows
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    metrics = {}
    worst = {}
    for metric in campaign.metrics:
        stats = metrics[metric] = metric_statistics([r[metric] for r in ok])
        if stats["unavailable"] or (metric in campaign.unavailable and not ok):
            stats["unavailable_reason"] = unavailable_reason(campaign, metric,
                                                             stats["unavailable"], len(ok))
        ranked = sorted((r for r in ok if r[metric] is not None and math.isfinite(r[metric])),
                        key=lambda r: r[metric], reverse=True)[:WORST_PER_METRIC]
        worst[metric] = [{"sample": r["sample"], "key": r["key"], "value": r[metric],
                          "parameters": {p.name: r[p.name] for p in campaign.parameters},
                          "command": rerun_command(plan, r)} for r in ranked]
    reasons = Counter(r["reason"] for r in failed)
    from quadcosim.paper.project import fmu_flavours, scenario_flavour

    flavour = scenario_flavour(fmu_flavours(campaign.scenario))
    this_run = {"samples": len(result.ran), "fmus": flavour, "wall_time_s": result.wall_time_s,
                "workers": result.workers,
                "samples_per_minute": (60 * len(result.ran) / result.wall_time_s
                                       if result.wall_time_s > 0 else None),
                "mean_sample_wall_time_s": (float(np.mean([r["wall_time_s"] for r in ok]))
                                            if ok else None)}
    return json_ready({
        "campaign": campaign.name, "source": campaign.source,
        "scenario": str(campaign.scenario_path), "overrides": campaign.overrides,
        "sampling": campaign.sampling, "seed": campaign.seed, "samples": campaign.samples,
        "fmus": flavour,
        "parameters": [p.describe() for p in campaign.parameters],
        "finished": len(rows), "ok": len(ok), "failed": len(failed),
        "failure_reasons": [{"reason": k, "count": v} for k, v in reasons.most_common()],
        "failed_samples": [{"sample": r["sample"], "key": r["key"], "reason": r["reason"],
                            "parameters": {p.name: r[p.name] for p in campaign.parameters},
                            "command": rerun_command(plan, r)} for r in failed],
        "metrics": metrics,
        "worst": worst,
        "run": this_run,
        "runs": [*_previous_runs(result.out_dir), this_run] if result.ran
        else _previous_runs(result.out_dir),
    })


def _previous_runs(out_dir: Path) -> list[dict]:
    """The ``runs`` history of an existing ``campaign.json`` (a resumed campaign's earlier
    calls), or []."""
    try:
        return list(json.loads((Path(out_dir) / "campaign.json").read_text()).get("runs", []))
    except (OSError, ValueError):
        return []


def write_campaign_report(plan, result, plots: bool = True) -> tuple[dict, list[str]]:
    """Write ``campaign.json`` (and the plots); return the summary and the file names.

    Parameters
    ----------
    plan : Plan
        The campaign's plan.
    result : CampaignResult
        The campaign's rows and run statistics; files go into its ``out_dir``.
    plots : bool
        Also write the PNG plots (:func:`write_plots`) and ``campaign.html``
        (:func:`write_campaign_page`).

    Returns
    -------
    summary : dict
        :func:`summarise`'s dict plus ``files``, the campaign folder's files.
    files : list of str
        Names of the files this call wrote (the plots, the page, then ``campaign.json``).
    """
    summary = summarise(plan, result)
    files = []
    if plots:
        files += write_plots(plan, result)
        files += write_campaign_page(plan, result, summary)
    summary["files"] = ["samples.csv", TRAJECTORIES_NAME, *files, "campaign.json"]
    write_json_atomic(result.out_dir / "campaign.json", summary)
    return summary, [*files, "campaign.json"]


# --------------------------------------------------------------------------- plots

def _floats(values: list) -> np.ndarray:
    """A metric's values as floats, NaN where it was not measured (None)."""
    return np.array([math.nan if v is None else v for v in values], dtype=float)


def write_plots(plan, result) -> list[str]:
    """Histograms and ECDFs, metric vs parameter scatter, trajectory envelope.

    Parameters
    ----------
    plan : Plan
        The campaign's plan (its metrics and uncertain parameters).
    result : CampaignResult
        The campaign's rows; the trajectories are read from ``trajectories.jsonl`` in its
        ``out_dir``, where the plots are written.

    Returns
    -------
    list of str
        Names of the PNG files written: ``metrics.png``, ``metrics_vs_parameters.png`` and,
        with trajectories, ``trajectory_envelope.png``; none without a successful sample.
    """
    from quadcosim.paper.figures import new_subplots  # Agg: no pyplot, no backend chosen

    campaign = plan.campaign
    ok = [r for r in result.rows if r["status"] == "ok"]
    if not ok:
        return []
    files = []
    metrics = campaign.metrics
    fig, axes = new_subplots(len(metrics), 2, figsize=(10, 2.4 * len(metrics)), squeeze=False)
    for i, metric in enumerate(metrics):
        values = _floats([r[metric] for r in ok])
        values = values[np.isfinite(values)]
        hist, ecdf = axes[i]
        if metric in campaign.unavailable:
            hist.set_title(f"unavailable: {campaign.unavailable[metric]}", fontsize=7)
        if values.size:
            hist.hist(values, bins=min(30, max(5, values.size // 5)), color="C0")
            x = np.sort(values)
            ecdf.step(x, np.arange(1, x.size + 1) / x.size, where="post", color="C1")
            for q in PERCENTILES:
                ecdf.axvline(np.percentile(values, q), color="grey", lw=0.7, ls=":")
        hist.set_ylabel("samples")
        ecdf.set_ylabel("ECDF")
        for ax in (hist, ecdf):
            ax.set_xlabel(metric)
            ax.grid(alpha=0.3)
    fig.suptitle(f"{campaign.name}: {len(ok)} samples ({len(result.rows) - len(ok)} failed); "
                 f"dotted: p5, p50, p95")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.4 / fig.get_figheight()))
    files.append(save_figure(fig, result.out_dir / "metrics.png"))

    shown = metrics[:MAX_SCATTER_METRICS]
    params = campaign.parameters
    fig, axes = new_subplots(len(shown), len(params),
                             figsize=(3.2 * len(params), 2.4 * len(shown)), squeeze=False)
    for i, metric in enumerate(shown):
        for j, p in enumerate(params):
            ax = axes[i][j]
            ax.scatter([r[p.name] for r in ok], _floats([r[metric] for r in ok]), s=6,
                       color="C0")
            failed = [r for r in result.rows if r["status"] != "ok"]
            for r in failed:
                ax.axvline(r[p.name], color="C3", lw=0.6, alpha=0.6)
            ax.axvline(p.nominal, color="grey", lw=0.7, ls="--")
            if i == len(shown) - 1:
                ax.set_xlabel(p.name)
            if j == 0:
                ax.set_ylabel(metric, fontsize=8)
            ax.grid(alpha=0.3)
    fig.suptitle("metric against each uncertain parameter (dashed: nominal, red: failed)")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.4 / fig.get_figheight()))
    files.append(save_figure(fig, result.out_dir / "metrics_vs_parameters.png"))

    trajectories = read_trajectories(result.out_dir / TRAJECTORIES_NAME)
    keys = {r["key"] for r in ok}
    series = [t for k, t in trajectories.items() if k in keys and t.get("time")]
    if series:
        n = min(len(t["time"]) for t in series)
        time_s = np.array(series[0]["time"][:n])
        names = [a for a in ("x", "y", "z", "error") if all(a in t for t in series)]
        # left: the signals; right: their spread about the median, which is often far too
        # small to see on the left
        fig, axes = new_subplots(len(names), 2, figsize=(13, 2.2 * len(names)), sharex=True,
                                 squeeze=False)
        for (ax, dev), name in zip(axes, names):
            values = np.array([t[name][:n] for t in series])
            median = np.median(values, 0)
            for target, shift in ((ax, 0.0), (dev, median)):
                target.fill_between(time_s, values.min(0) - shift, values.max(0) - shift,
                                    color="C0", alpha=0.2, label="min–max")
                target.fill_between(time_s, np.percentile(values, 5, 0) - shift,
                                    np.percentile(values, 95, 0) - shift, color="C0",
                                    alpha=0.4, label="p5–p95")
                target.grid(alpha=0.3)
            ax.plot(time_s, median, color="C0", lw=1, label="median")
            unit = "3-D error (m)" if name == "error" else f"{name} (m)"
            ax.set_ylabel(unit)
            dev.set_ylabel(f"{name} − median (m)")
        axes[0, 0].legend(loc="upper left", fontsize=8)
        axes[-1, 0].set_xlabel("time (s)")
        axes[-1, 1].set_xlabel("time (s)")
        fig.suptitle(f"{campaign.name}: envelope of {len(series)} position trajectories")
        fig.tight_layout(rect=(0, 0, 1, 1 - 0.4 / fig.get_figheight()))
        files.append(save_figure(fig, result.out_dir / "trajectory_envelope.png"))
    return files


# --------------------------------------------------------------------------- the page

#: Colours of the page: samples, failed samples, nominal values, the envelope's bands.
BLUE, RED, GREY = "#1f77b4", "#d62728", "#7f7f7f"
#: Height of one row of the page's figures (CSS pixels).
ROW_PX = 210


def metric_label(metric: str) -> str:
    """A flattened metric name with its unit, e.g. ``position.rmse_3d_m (m)``.

    Parameters
    ----------
    metric : str
        The name (its unit is its suffix: ``_m``, ``_deg``, ``_rad``, ``_s``).

    Returns
    -------
    str
    """
    for suffix, unit in (("_deg", "deg"), ("_rad", "rad"), ("_m", "m"), ("_s", "s")):
        if metric.endswith(suffix):
            return f"{metric} ({unit})"
    return metric


def _grid(rows: int, columns: int, gap_x: float = 0.08, gap_y: float | None = None):
    """Domains of a rows × columns grid of subplots: ((x0, x1), (y0, y1)) per cell, row-major
    from the top."""
    gap_y = 0.35 / rows if gap_y is None else gap_y
    width = (1 - gap_x * (columns - 1)) / columns
    height = (1 - gap_y * (rows - 1)) / rows
    return [[((j * (width + gap_x), j * (width + gap_x) + width),
              (1 - i * (height + gap_y) - height, 1 - i * (height + gap_y)))
             for j in range(columns)] for i in range(rows)]


def _axis_names(k: int) -> tuple[str, str, str, str]:
    """Layout keys and trace references of subplot k (0-based): xaxis, yaxis, x, y."""
    suffix = "" if k == 0 else str(k + 1)
    return f"xaxis{suffix}", f"yaxis{suffix}", f"x{suffix}", f"y{suffix}"


def _distributions(page: Page, campaign, ok: list[dict]) -> None:
    """Histogram and ECDF of each metric (the hover gives the value and the fraction)."""
    metrics = campaign.metrics
    cells = _grid(len(metrics), 2)
    data, layout = [], {"showlegend": False, "margin": {"l": 70, "r": 20, "t": 40, "b": 50},
                        "title": {"text": "Distribution of each metric over the samples "
                                          "(dotted: p5, p50, p95)"},
                        "shapes": [], "annotations": []}
    for i, metric in enumerate(metrics):
        values = _floats([r[metric] for r in ok])
        values = values[np.isfinite(values)]
        label = metric_label(metric)
        for j in range(2):
            xa, ya, x, y = _axis_names(2 * i + j)
            (x0, x1), (y0, y1) = cells[i][j]
            layout[xa] = {"domain": [x0, x1], "anchor": y, "title": {"text": label}}
            layout[ya] = {"domain": [y0, y1], "anchor": x,
                          "title": {"text": "samples" if j == 0 else "ECDF"}}
            if j == 1:
                layout[xa]["matches"] = _axis_names(2 * i)[2]
        hist_x, ecdf_x = _axis_names(2 * i)[2:], _axis_names(2 * i + 1)[2:]
        if metric in campaign.unavailable or not values.size:
            reason = campaign.unavailable.get(metric, "no finite value")
            layout["annotations"].append({"xref": f"{hist_x[0]} domain",
                                          "yref": f"{hist_x[1]} domain", "x": 0.5, "y": 0.5,
                                          "showarrow": False, "text": escape(
                                              f"unavailable: {reason}")[:120]})
        if not values.size:  # an empty trace, so that the subplot and its note are drawn
            data.append({"type": "scatter", "x": [], "y": [], "xaxis": hist_x[0],
                         "yaxis": hist_x[1], "hoverinfo": "skip"})
            continue
        sorted_values = np.sort(values)
        data.append({"type": "histogram", "x": page.array(f"hist.{metric}", values, "f8"),
                     "xaxis": hist_x[0], "yaxis": hist_x[1], "marker": {"color": BLUE},
                     "nbinsx": min(30, max(5, values.size // 5)), "name": metric,
                     "hovertemplate": "%{x}: %{y} samples<extra></extra>"})
        data.append({"type": "scatter", "mode": "lines", "line": {"shape": "hv",
                                                                   "color": "#ff7f0e"},
                     "x": page.array(f"ecdf.{metric}", sorted_values, "f8"),
                     "y": page.array(f"ecdf.{metric}.p",
                                     np.arange(1, values.size + 1) / values.size),
                     "xaxis": ecdf_x[0], "yaxis": ecdf_x[1], "name": metric,
                     "hovertemplate": "%{x:.6g}: %{y:.1%} of the samples at or below"
                                      "<extra></extra>"})
        for q in PERCENTILES:
            at = float(np.percentile(values, q))
            layout["shapes"].append({"type": "line", "xref": ecdf_x[0],
                                     "yref": f"{ecdf_x[1]} domain", "x0": at, "x1": at,
                                     "y0": 0, "y1": 1,
                                     "line": {"color": GREY, "width": 1, "dash": "dot"}})
    page.figure("distributions", data, layout, ROW_PX * len(metrics) + 100)


def _scatter(page: Page, plan, rows: list[dict]) -> None:
    """Each metric against each uncertain parameter; hover names the sample, a click shows
    the command that re-runs it."""
    campaign = plan.campaign
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    shown, params = campaign.metrics[:MAX_SCATTER_METRICS], campaign.parameters
    cells = _grid(len(shown), len(params), gap_x=0.3 / max(1, len(params)))
    commands = [[r["sample"], rerun_command(plan, r)] for r in ok]
    data, layout = [], {"showlegend": False, "hovermode": "closest",
                        "margin": {"l": 80, "r": 20, "t": 40, "b": 60}, "shapes": [],
                        "title": {"text": "Each metric against each uncertain parameter "
                                          "(dashed: nominal; red: failed samples)"}}
    for i, metric in enumerate(shown):
        y_values = page.array(f"metric.{metric}", _floats([r[metric] for r in ok]), "f8")
        for j, p in enumerate(params):
            k = i * len(params) + j
            xa, ya, x, y = _axis_names(k)
            (x0, x1), (y0, y1) = cells[i][j]
            layout[xa] = {"domain": [x0, x1], "anchor": y,
                          "title": {"text": p.name if i == len(shown) - 1 else ""}}
            layout[ya] = {"domain": [y0, y1], "anchor": x,
                          "title": {"text": metric_label(metric) if j == 0 else "",
                                    "font": {"size": 10}}}
            if i:
                layout[xa]["matches"] = _axis_names(j)[2]
            data.append({"type": "scatter", "mode": "markers", "xaxis": x, "yaxis": y,
                         "x": page.array(f"param.{p.name}", [r[p.name] for r in ok], "f8"),
                         "y": y_values, "customdata": commands,
                         "marker": {"color": BLUE, "size": 6}, "name": metric,
                         "hovertemplate": f"sample %{{customdata[0]}}<br>{escape(p.name)} = "
                                          f"%{{x:.6g}}<br>{escape(metric)} = %{{y:.6g}}"
                                          "<extra>click: the command that re-runs it</extra>"})
            lines = [(p.nominal, GREY, "dash")] + [(r[p.name], RED, "solid") for r in failed]
            for at, colour, dash in lines:
                if at is not None and math.isfinite(at):
                    layout["shapes"].append({"type": "line", "xref": x, "yref": f"{y} domain",
                                             "x0": at, "x1": at, "y0": 0, "y1": 1,
                                             "line": {"color": colour, "width": 1,
                                                      "dash": dash}})
    page.figure("scatter", data, layout, ROW_PX * len(shown) + 110)
    page.on_click("scatter", "rerun", index=1)
    page.add_html('<p class="note">Clicked sample, re-run alone:</p>'
                  '<pre id="rerun">(click a point)</pre>')


def _envelope(page: Page, campaign, series: list[dict]) -> None:
    """Min–max and p5–p95 bands and the median of the positions and the 3-D error, then the
    same bands about the median (the spread is often µm, invisible on the signal's scale),
    on one time axis (the hover reads every row at one instant); every sample's path in
    3-D."""
    n = min(len(t["time"]) for t in series)
    time_s = np.array(series[0]["time"][:n])
    t = page.array("time", time_s, "f8")
    names = [a for a in ("x", "y", "z", "error") if all(a in s for s in series)]
    rows = [(name, False) for name in names] + [(name, True) for name in names]
    cells = _grid(len(rows), 1, gap_y=0.25 / len(rows))
    data, layout = [], {"hovermode": "x unified", "hoversubplots": "axis",
                        "showlegend": False, "margin": {"l": 80, "r": 20, "t": 40, "b": 50},
                        "title": {"text": f"Envelope of {len(series)} position trajectories: "
                                          "min–max (light), p5–p95 (dark), median (line)"},
                        "xaxis": {"title": {"text": "time (s)"}, "anchor": f"y{len(rows)}",
                                  "showspikes": True, "spikemode": "across",
                                  "spikesnap": "cursor", "spikethickness": 1,
                                  "spikecolor": "#444", "hoverformat": ".3f"}}
    for i, (name, about_median) in enumerate(rows):
        values = np.array([s[name][:n] for s in series], dtype=float)
        median = np.median(values, 0)
        shift = median if about_median else 0.0
        _, ya, _, y = _axis_names(i)
        (_, _), (y0, y1) = cells[i][0]
        label = "3-D error" if name == "error" else name
        label = f"{label} − median (m)" if about_median else f"{label} (m)"
        key = f"{name}{'.dev' if about_median else ''}"
        layout[ya] = {"domain": [y0, y1], "anchor": "x", "title": {"text": label},
                      "automargin": True}
        bands = (("min–max", values.min(0), values.max(0), 0.2),
                 ("p5–p95", np.percentile(values, 5, 0), np.percentile(values, 95, 0), 0.4))
        for band, low, high, alpha in bands:
            below, above = band.split("–")
            common = {"type": "scatter", "mode": "lines", "x": t, "xaxis": "x", "yaxis": y,
                      "line": {"width": 0}, "legendgroup": band, "hovertemplate": "%{y:.6g}",
                      "hoveron": "points"}  # a fill's default (fills) hides the x hover
            data.append({**common, "y": page.array(f"{key}.{band}.low", low - shift),
                         "showlegend": False, "name": f"{below} {label}"})
            data.append({**common, "y": page.array(f"{key}.{band}.high", high - shift),
                         "fill": "tonexty", "fillcolor": f"rgba(31,119,180,{alpha})",
                         "name": f"{above} {label}", "showlegend": False})
        if not about_median:
            data.append({"type": "scatter", "mode": "lines", "x": t, "xaxis": "x", "yaxis": y,
                         "y": page.array(f"{name}.median", median),
                         "line": {"color": BLUE, "width": 1.5},
                         "name": f"median {label}", "showlegend": False,
                         "hovertemplate": "%{y:.6g}"})
    page.figure("envelope", data, layout, ROW_PX * len(rows) + 100, autoscale_y=True)

    if all(a in names for a in "xyz"):  # every path in one trace, NaN between samples
        gap = np.full((len(series), 1), np.nan)
        paths = {a: np.hstack([np.array([s[a][:n] for s in series]), gap]).ravel()
                 for a in "xyz"}
        sample = np.repeat(np.array([s["sample"] for s in series], dtype=float), n + 1)
        data = [{"type": "scatter3d", "mode": "lines", "name": "samples",
                 "x": page.array("path.x", paths["x"]), "y": page.array("path.y", paths["y"]),
                 "z": page.array("path.z", paths["z"]),
                 "customdata": page.array("path.sample", sample),
                 "line": {"color": BLUE, "width": 2},
                 "hovertemplate": "sample %{customdata}<br>x = %{x:.4f} m<br>"
                                  "y = %{y:.4f} m<br>z = %{z:.4f} m<extra></extra>"}]
        layout = {"title": {"text": f"The {len(series)} samples' paths in 3-D"},
                  "margin": {"l": 0, "r": 0, "t": 40, "b": 0},
                  "scene": scene()}
        page.figure("paths3d", data, layout, 600)


def _statistics_table(summary: dict) -> str:
    head = "".join(f"<th>{h}</th>" for h in ("metric", "n", "p5", "p50", "p95", "min", "max",
                                             "mean", "not finite", "unavailable"))
    rows = []
    for metric, stats in summary["metrics"].items():
        cells = "".join(f"<td>{'n/a' if stats.get(k) is None else format(stats[k], '.4g')}"
                        "</td>" for k in ("p5", "p50", "p95", "min", "max", "mean"))
        reason = stats.get("unavailable_reason")
        unavailable = f"{stats['unavailable']}" + (f": {escape(reason)}" if reason else "")
        rows.append(f"<tr><td>{escape(metric_label(metric))}</td><td>{stats['n']}</td>{cells}"
                    f"<td>{stats['non_finite']}</td><td>{unavailable}</td></tr>")
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"


def campaign_page(plan, result, summary: dict) -> Page | None:
    """The campaign's interactive page (module docstring).

    Parameters
    ----------
    plan : Plan
        The campaign's plan.
    result : CampaignResult
        Its rows; the trajectories are read from ``trajectories.jsonl`` in its ``out_dir``.
    summary : dict
        :func:`summarise`'s dict (the metric statistics, the failures).

    Returns
    -------
    Page or None
        None without a successful sample (nothing to draw).
    """
    campaign = plan.campaign
    ok = [r for r in result.rows if r["status"] == "ok"]
    if not ok:
        return None
    page = Page(f"{campaign.name} — quadcosim campaign")
    page.add_html(f"<h1>{escape(campaign.name)}</h1>")
    meta = [f"scenario {escape(summary['scenario'])}",
            f"{summary['samples']} samples, {escape(summary['sampling'])}, seed "
            f"{summary['seed']}", f"{summary['ok']} ok, {summary['failed']} failed"]
    if summary.get("overrides"):
        meta.append("--set " + escape(" ".join(summary["overrides"])))
    page.add_html(f'<p class="meta">{" · ".join(meta)}</p>')
    page.add_html("<h2>Metrics</h2>" + _statistics_table(summary))
    if summary["failed_samples"]:
        items = "".join(f"<tr><td>{f['sample']}</td><td>{escape(f['reason'])}</td>"
                        f"<td><code>{escape(f['command'])}</code></td></tr>"
                        for f in summary["failed_samples"])
        page.add_html("<h2>Failed samples</h2><table><tr><th>sample</th><th>reason</th>"
                      f"<th>re-run</th></tr>{items}</table>")
    _distributions(page, campaign, ok)
    _scatter(page, plan, result.rows)
    trajectories = read_trajectories(result.out_dir / TRAJECTORIES_NAME)
    keys = {r["key"]: r["sample"] for r in ok}
    series = [dict(t, sample=keys[k]) for k, t in trajectories.items()
              if k in keys and t.get("time")]
    if series:
        _envelope(page, campaign, series)
    page.add_html('<p class="note">Drag to zoom, double-click to reset; hover a point for its '
                  'sample and values. Exact values: samples.csv and campaign.json.</p>')
    return page


def write_campaign_page(plan, result, summary: dict) -> list[str]:
    """Write ``campaign.html`` (:func:`campaign_page`) into the campaign's folder.

    Parameters
    ----------
    plan : Plan
        The campaign's plan.
    result : CampaignResult
        Its rows and ``out_dir``.
    summary : dict
        :func:`summarise`'s dict.

    Returns
    -------
    list of str
        ``["campaign.html"]``, or [] without a successful sample.
    """
    page = campaign_page(plan, result, summary)
    return [] if page is None else [page.write(result.out_dir / CAMPAIGN_PAGE)]
