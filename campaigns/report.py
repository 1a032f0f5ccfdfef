"""The campaign's summary (``campaign.json``) and plots, from its table and trajectories."""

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

from .files import TRAJECTORIES_NAME, read_trajectories

PERCENTILES = (5, 50, 95)
WORST_PER_METRIC = 3
MAX_SCATTER_METRICS = 6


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
        A shell-quoted command line: the campaign's overrides, the sample's, and ``--out
        results/<campaign>-sample-<index>``.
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
        JSON-ready (NaN and infinities as None): the campaign's definition, counts of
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
    this_run = {"samples": len(result.ran), "wall_time_s": result.wall_time_s,
                "workers": result.workers,
                "samples_per_minute": (60 * len(result.ran) / result.wall_time_s
                                       if result.wall_time_s > 0 else None),
                "mean_sample_wall_time_s": (float(np.mean([r["wall_time_s"] for r in ok]))
                                            if ok else None)}
    return json_ready({
        "campaign": campaign.name, "source": campaign.source,
        "scenario": str(campaign.scenario_path), "overrides": campaign.overrides,
        "sampling": campaign.sampling, "seed": campaign.seed, "samples": campaign.samples,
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
        Also write the PNG plots (:func:`write_plots`).

    Returns
    -------
    summary : dict
        :func:`summarise`'s dict plus ``files``, the campaign folder's files.
    files : list of str
        Names of the files this call wrote (the plots, then ``campaign.json``).
    """
    summary = summarise(plan, result)
    files = []
    if plots:
        files += write_plots(plan, result)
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    campaign = plan.campaign
    ok = [r for r in result.rows if r["status"] == "ok"]
    if not ok:
        return []
    files = []
    metrics = campaign.metrics
    fig, axes = plt.subplots(len(metrics), 2, figsize=(10, 2.4 * len(metrics)), squeeze=False)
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
    fig, axes = plt.subplots(len(shown), len(params),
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
        fig, axes = plt.subplots(len(names), 2, figsize=(13, 2.2 * len(names)), sharex=True,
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
