"""The tables and figures of ``docs/tracking.md``, reproducibly.

``python -m quadcosim.analysis.tracking [--campaign results/campaigns/X/campaign.json]``

* co-simulates every scenario of :data:`TRACKING_CASES` (paper mode against enhanced mode) and
  :data:`LIMIT_CASES` through the FMUs (``quadcosim.orchestrator.run``, in memory, two
  processes), and measures each run (:func:`run_figures`);
* runs the design study of :data:`DESIGN_VARIANTS` in-process (the in-process loop equals
  the co-simulation: tests/models and tests/fmus);
* evaluates the linear analysis of the loops as closed (:mod:`quadcosim.analysis.enhanced`);
* rewrites the blocks between ``<!-- BEGIN GENERATED name -->`` and
  ``<!-- END GENERATED name -->`` of docs/tracking.md and the PNG figures in docs/tracking/.
  The campaign block is rewritten from a ``campaign.json`` of ``quadcosim sweep`` when one is
  given (``scenarios/campaigns/enhanced-figure-eight.toml``), else left as it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import re
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.metrics import reference_positions, tracking_metrics
from quadcosim.models.parameters import (
    ESSPCParameters,
    HinfParameters,
    RotorLimits,
    enhanced_esspc_parameters,
)
from quadcosim.models.plant import RotorMixer, generalised_to_body
from quadcosim.models.trajectories import FigureEight, Helix, circle

from . import enhanced
from .margins import Value

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "tracking.md"
FIGURES = ROOT / "docs" / "tracking"
SCENARIOS = ROOT / "scenarios"
#: Control counts as lost from the first instant the tilt exceeds this (deg).
LOST_TILT_DEG = 60.0
_BLOCK = re.compile(r"(<!-- BEGIN GENERATED (\w+) -->\n).*?(<!-- END GENERATED \2 -->)", re.S)

#: (label, paper-mode scenario, enhanced-mode scenario), relative to scenarios/.
TRACKING_CASES = (
    ("helix (the paper's scenario)", "paper.toml", "enhanced.toml"),
    ("circle r = 1 m, ω = 1 rad/s", "tracking/circle-paper.toml",
     "tracking/circle-enhanced.toml"),
    ("figure-eight of issue 13", "tracking/figure-eight-paper.toml",
     "tracking/figure-eight-enhanced.toml"),
    ("3-D way-point slalom", "tracking/slalom-paper.toml", "tracking/slalom-enhanced.toml"),
    ("position step (1, 1, 1) m", "tracking/step-paper.toml", "tracking/step-enhanced.toml"),
    ("helix in wind", "tracking/helix-wind-paper.toml", "tracking/helix-wind-enhanced.toml"),
)

#: (scenario, what it shows), relative to scenarios/.
LIMIT_CASES = (
    ("limits/paper-rotor.toml", "paper's scenario and law, rotor limits"),
    ("limits/rotor-helix.toml", "enhanced helix, rotor limits, moments saturated + anti-windup, "
                                "disturbances / 10"),
    ("limits/figure-eight-rotor-unlimited.toml", "enhanced figure-eight, rotor limits, H∞ law "
                                                 "unsaturated"),
    ("limits/figure-eight-rotor-windup.toml", "… moments saturated, no anti-windup"),
    ("limits/figure-eight-rotor.toml", "… moments saturated + anti-windup"),
    ("limits/step-rotor.toml", "3 m / 2 m step, rotor limits, E-SSPC unconstrained"),
    ("limits/step-rotor-qp.toml", "… E-SSPC thrust/tilt QP (U1 ≤ 11 N, tilt ≤ 0.3 rad)"),
    ("limits/lost-rotor-half.toml", "enhanced helix, rotor 1 at 50 % from 20 s"),
    ("limits/lost-rotor.toml", "enhanced helix, rotor 1 lost at 20 s"),
)

ENHANCED = enhanced_esspc_parameters()
_LONG = dict(sample_time=0.1, N2_z=14, Nu_z=14, N2_xy=14, Nu_xy=14)
_KEPT = dict(sample_time=0.1, N2_z=6, Nu_z=6, N2_xy=6, Nu_xy=6)

#: The design study: (label, E-SSPC, H∞) run in-process on the helix, figure-eight, circle.
DESIGN_VARIANTS = (
    ("paper (T = 0.2 s, N = 3)", ESSPCParameters(), HinfParameters()),
    ("cause check: H∞ reference filter at 200 rad/s (delay 0.01 s)", ESSPCParameters(),
     HinfParameters(ref_filter_omega=200.0)),
    ("feed-forward lead 0.1 s", ESSPCParameters(feedforward_lead=0.1), HinfParameters()),
    ("T = 0.1 s, horizon time kept (N = 6)", ESSPCParameters(**_KEPT), HinfParameters()),
    ("T = 0.1 s, N = 6, lead 0.1 s", ESSPCParameters(**_KEPT, feedforward_lead=0.1),
     HinfParameters()),
    ("T = 0.1 s, horizon 1.4 s (N = 14)", ESSPCParameters(**_LONG), HinfParameters()),
    ("T = 0.1 s, N = 14, lead 0.1 s", ESSPCParameters(**_LONG, feedforward_lead=0.1),
     HinfParameters()),
    ("enhanced: T = 0.1 s, N = 14, lead 0.1 s, observer τ = 0.3 s", ENHANCED, HinfParameters()),
)
DESIGN_PATHS = (("helix", Helix()), ("figure-eight", FigureEight(1.5, 0.6, 1.5, 0.0)),
                ("circle", circle(1.0, 1.0, 1.0, 0.0)))


# --------------------------------------------------------------------------- measuring runs

def commanded_rotor_thrusts(time, columns, arm_length: float, limits: RotorLimits,
                            every: int = 1) -> np.ndarray:
    """Rotor thrusts (N, shape (n, 4)) that the commanded U1 and moments need, through the
    '+' mixer of :class:`quadcosim.models.plant.RotorMixer` at the recorded attitude, every
    ``every``-th row (the generalised moments mapped to body moments, τ_b = W⁻ᵀ τ_η).

    Parameters
    ----------
    time : array of shape (n,)
        Recorded instants (s); only its length is used.
    columns : mapping
        Recorded columns: ``mpc.U1`` (N), ``plant.phi``, ``plant.theta`` (rad) and
        ``hinf.tau_phi`` … ``tau_psi`` (N·m, generalised moments).
    arm_length : float
        Arm length l of the plant (m).
    limits : RotorLimits
        Supplies the yaw coefficient k (m) of the mixer; the thrusts are not limited.
    every : int
        Row stride.
    """
    mixer = RotorMixer(arm_length, limits)
    rows = range(0, len(time), every)
    return np.array([mixer.thrusts_for(
        columns["mpc.U1"][k],
        *generalised_to_body(columns["plant.phi"][k], columns["plant.theta"][k],
                             tuple(columns[f"hinf.tau_{a}"][k] for a in ("phi", "theta", "psi"))))
        for k in rows])


def run_figures(time, columns, metrics: dict | None, arm_length: float,
                limits: RotorLimits, failed_at: float | None = None) -> dict:
    """What the tables of docs/tracking.md state about one run.

    Parameters
    ----------
    time, columns : arrays
        The recorded run (``plant.*``, ``mpc.U1``, ``hinf.tau_*``).
    metrics : dict or None
        ``tracking_metrics`` of the run (None when it failed).
    arm_length : float
        l (m) of the plant, for the mixer.
    limits : RotorLimits
        The rotors the commands are measured against (the plant's own in rotor mode).
    failed_at : float, optional
        Time (s) at which the run failed (the plant's state became non-finite).

    Returns
    -------
    dict
        ``lost_at_s``: the first time the tilt exceeds :data:`LOST_TILT_DEG` or the run failed
        (None if neither); ``rmse_m``, ``max_m`` (None when lost), ``attitude_peaks_deg``
        (axis → peak of the attitude error after its disturbance step), ``tilt_max_deg``,
        ``U1_max_N``, ``tau_max_Nm`` (3), ``rotor_needed_N`` ([min, max] of the rotor thrusts
        the commands need), ``limit_hit`` (some needed thrust outside the limits),
        ``saturated_fraction``; all up to the loss.
    """
    time = np.asarray(time)
    with np.errstate(invalid="ignore"):
        tilt = np.degrees(np.arccos(np.clip(np.cos(columns["plant.phi"])
                                            * np.cos(columns["plant.theta"]), -1.0, 1.0)))
    flipped = np.nonzero(~(tilt <= LOST_TILT_DEG))[0]
    lost_at = float(time[flipped[0]]) if flipped.size else None
    if failed_at is not None and (lost_at is None or failed_at < lost_at):
        lost_at = failed_at
    keep = time < lost_at if lost_at is not None else np.ones(time.size, dtype=bool)
    cols = {k: np.asarray(v)[keep] for k, v in columns.items()}
    thrusts = commanded_rotor_thrusts(time[keep], cols, arm_length, limits, every=5)
    outside = np.any((thrusts < limits.thrust_min - 1e-12) | (thrusts > limits.thrust_max + 1e-12),
                     axis=1)
    out = {"rmse_m": None, "max_m": None, "attitude_peaks_deg": {},
           "tilt_max_deg": float(tilt[keep].max()), "U1_max_N": float(np.max(cols["mpc.U1"])),
           "tau_max_Nm": [float(np.max(np.abs(cols[f"hinf.tau_{a}"])))
                          for a in ("phi", "theta", "psi")],
           "rotor_needed_N": [float(thrusts.min()), float(thrusts.max())],
           "limit_hit": bool(outside.any()), "saturated_fraction": float(outside.mean()),
           "lost_at_s": lost_at}
    if metrics is not None and lost_at is None:
        out["rmse_m"] = metrics["position"]["rmse_3d_m"]
        out["max_m"] = metrics["position"]["max_3d_m"]
        out["attitude_peaks_deg"] = {r["axis"]: r["peak_deg"]
                                     for r in metrics["disturbance_responses"]}
    return out


def run_case(relative: str) -> dict:
    """Co-simulate scenarios/``relative`` in memory and measure it (:func:`run_figures`).

    A run that fails (:class:`quadcosim.errors.SimulationError`) is measured up to the
    failure, without tracking metrics. The rotor limits are the plant's own in rotor mode,
    the defaults of :class:`RotorLimits` otherwise.

    Parameters
    ----------
    relative : str
        Scenario file relative to ``scenarios/``, e.g. ``tracking/circle-paper.toml``.

    Returns
    -------
    dict
        ``scenario`` (``relative``), ``figures`` (:func:`run_figures`), and the recorded
        ``time`` (s) and ``columns``.
    """
    from quadcosim.errors import SimulationError
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    scenario = load(SCENARIOS / relative)
    plant = scenario.instances["plant"]
    failed_at = None
    try:
        result = run(scenario, write=False, plots=False, collect=True)
    except SimulationError as exc:
        result = exc.result
        failed_at = float(result.time[-1])
    rotor_mode = bool(plant.value("rotor_mode"))
    limits = (RotorLimits(thrust_min=plant.value("thrust_min"),
                          thrust_max=plant.value("thrust_max"),
                          yaw_coefficient=plant.value("yaw_coefficient"))
              if rotor_mode else RotorLimits())
    metrics = result.summary.get("metrics") if failed_at is None else None
    figures = run_figures(result.time, result.columns, metrics,
                          plant.value("l"), limits, failed_at)
    return {"scenario": relative, "figures": figures, "time": result.time,
            "columns": result.columns}


# --------------------------------------------------------------------------- the design study

def design_study(variants=DESIGN_VARIANTS) -> list[dict]:
    """In-process runs of the ``variants`` (label, E-SSPC, H∞) on :data:`DESIGN_PATHS` with the
    paper's moment steps, and the linear figures of each variant.

    Parameters
    ----------
    variants : sequence of (str, ESSPCParameters, HinfParameters)
        Label and tuning of each variant.

    Returns
    -------
    list of dict
        Per variant: ``variant`` (label), ``paths`` (path name → [3-D RMSE, max] in m),
        ``xy`` (the x–y loop's dominant rate (1/s), gain margin (dB), phase margin (deg),
        sensitivity peak and peak position deviation after a 1 N·m moment step (m), from
        :mod:`quadcosim.analysis.enhanced`) and ``feedforward_error_1_2``, |E(ω)| of the
        feed-forward at ω = 1.2 rad/s (dimensionless).
    """
    rows = []
    for label, esspc, hinf in variants:
        row = {"variant": label, "paths": {}}
        for name, trajectory in DESIGN_PATHS:
            config = ClosedLoopConfig(esspc=esspc, hinf=hinf, trajectory=trajectory)
            result = simulate(config)
            position = tracking_metrics(result.time, result.columns, trajectory,
                                        config.disturbances)["position"]
            row["paths"][name] = [position["rmse_3d_m"], position["max_3d_m"]]
        loop = enhanced.loop_numbers(enhanced.xy_loop(esspc, hinf),
                                     enhanced.moment_step_kick(hinf, esspc.g))
        row["xy"] = {k: loop[k] for k in ("dominant_rate_per_s", "gain_margin_db",
                                          "phase_margin_deg", "sensitivity_peak",
                                          "kick_peak_m")}
        row["feedforward_error_1_2"] = float(abs(enhanced.feedforward_error(
            1.2, esspc.sample_time, esspc.feedforward_lead, hinf)))
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- rendering

def _fmt(value, digits=4):
    """A number, None or a margins.Value in the tables' short form: ``—`` for a missing or
    undefined number, ``∞`` or ``> bound`` for an unbounded one."""
    if isinstance(value, Value):
        if value.above is None or value.defined:
            value = value.number
        else:
            return value.text(f".{digits}f", reason=False)
    return "—" if value is None else f"{value:.{digits}f}"


def _result_cells(f: dict) -> list[str]:
    if f["lost_at_s"] is not None:
        return [f"lost at {f['lost_at_s']:.2f} s (tilt > {LOST_TILT_DEG:g}°; the other "
                "figures until then)", "—"]
    return [_fmt(f["rmse_m"]), _fmt(f["max_m"])]


def tracking_table(rows: list[tuple[str, dict, dict]]) -> str:
    """Markdown table: each path in paper mode and in enhanced mode.

    Parameters
    ----------
    rows : list of (str, dict, dict)
        Path label, then the :func:`run_figures` dicts of its paper-mode and enhanced-mode
        runs.
    """
    head = ("| path | mode | RMSE 3-D [10, 40] s (m) | max (m) | attitude error peaks after "
            "the steps, ψ φ θ (deg) | max tilt (deg) | U1 max (N) | max \\|τ\\| φ θ ψ (N·m) "
            "| rotor thrusts the commands need (N) | a rotor limit hit (0–4 N) |")
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for label, paper, enh in rows:
        for mode, f in (("paper", paper), ("enhanced", enh)):
            peaks = " ".join(f"{f['attitude_peaks_deg'].get(a, math.nan):.2f}"
                             for a in ("psi", "phi", "theta"))
            hit = (f"yes ({100 * f['saturated_fraction']:.1f} % of the run)" if f["limit_hit"]
                   else "no")
            lines.append(f"| {label if mode == 'paper' else ''} | {mode} | "
                         + " | ".join(_result_cells(f)) + f" | {peaks} | {f['tilt_max_deg']:.1f} "
                         f"| {f['U1_max_N']:.2f} | "
                         + " ".join(f"{v:.3f}" for v in f["tau_max_Nm"])
                         + f" | {f['rotor_needed_N'][0]:.2f} … {f['rotor_needed_N'][1]:.2f} "
                         f"| {hit} |")
    return "\n".join(lines) + "\n"


def limits_table(rows: list[tuple[str, str, dict]]) -> str:
    """Markdown table of the actuator-limit scenarios.

    Parameters
    ----------
    rows : list of (str, str, dict)
        Scenario file, what it shows, and its :func:`run_figures` dict.
    """
    lines = ["| scenario | what | RMSE 3-D [10, 40] s (m) | max (m) | max tilt (deg) | "
             "U1 max (N) | rotor thrusts commanded (N) | commanded outside the rotors' "
             "0–4 N |", "|---|---|---|---|---|---|---|---|"]
    for scenario, what, f in rows:
        lines.append(f"| `{scenario}` | {what} | " + " | ".join(_result_cells(f))
                     + f" | {f['tilt_max_deg']:.1f} | {f['U1_max_N']:.2f} | "
                     f"{f['rotor_needed_N'][0]:.2f} … {f['rotor_needed_N'][1]:.2f} | "
                     f"{100 * f['saturated_fraction']:.1f} % of the run |")
    return "\n".join(lines) + "\n"


def design_table(rows: list[dict]) -> str:
    """Markdown table of the design study.

    Parameters
    ----------
    rows : list of dict
        :func:`design_study`'s rows.
    """
    lines = ["| variant | helix RMSE / max (m) | figure-eight RMSE / max (m) | circle RMSE / "
             "max (m) | \\|E(1.2 rad/s)\\| | x–y loop: ln ρ/T (1/s), GM (dB), PM (°), Ms | "
             "x–y peak after a 1 N·m step (m) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        xy = r["xy"]
        lines.append(f"| {r['variant']} | "
                     + " | ".join(f"{r['paths'][p][0]:.4f} / {r['paths'][p][1]:.4f}"
                                  for p, _ in DESIGN_PATHS)
                     + f" | {r['feedforward_error_1_2']:.4f} | "
                     f"{_fmt(xy['dominant_rate_per_s'], 3)}, {_fmt(xy['gain_margin_db'], 1)}, "
                     f"{_fmt(xy['phase_margin_deg'], 1)}, {_fmt(xy['sensitivity_peak'], 2)} | "
                     f"{_fmt(xy['kick_peak_m'])} |")
    return "\n".join(lines) + "\n"


def analysis_table(data: dict[str, dict]) -> str:
    """Markdown table of the linear analysis of the loops as closed, one row per mode/loop.

    Parameters
    ----------
    data : dict of str to dict
        Mode (``paper``, ``enhanced``) → :func:`quadcosim.analysis.enhanced.analyse`'s
        result (its ``loops`` and ``verdicts``).
    """
    lines = ["| mode | loop | poles \\|z\\| (largest) | ln ρ/T (1/s) | GM (dB) (lower) | PM (°) | "
             "ω_c (rad/s) | Ms | offset per 1 m/s² (m) | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for mode, d in data.items():
        verdicts = {v["loop"].split(" ")[1]: v["verdict"] for v in d["verdicts"]}
        for name, label in (("xy", "x–y"), ("height", "height")):
            n = d["loops"][name]
            lower = n["gain_margin_lower"]
            low = ("" if not lower.defined or lower.number == 0.0
                   else f" ({20 * math.log10(lower.number):.1f})")
            lines.append(f"| {mode} | {label} | {n['spectral_radius']:.4f} | "
                         f"{_fmt(n['dominant_rate_per_s'], 3)} | "
                         f"{_fmt(n['gain_margin_db'], 1)}{low} | "
                         f"{_fmt(n['phase_margin_deg'], 1)} | {_fmt(n['crossover_rad_s'], 2)} | "
                         f"{_fmt(n['sensitivity_peak'], 2)} | "
                         f"{_fmt(n['steady_error_per_unit_disturbance_m'])} | "
                         f"{verdicts[label]} |")
    return "\n".join(lines) + "\n"


def campaign_table(campaign: dict) -> str:
    """Markdown table of a campaign's percentiles (``campaign.json`` of quadcosim sweep).

    Parameters
    ----------
    campaign : dict
        The parsed ``campaign.json``: sample counts, sampling method, seed and per metric
        its p5, p50, p95, min, max and mean (the metric's unit).
    """
    stats = campaign["metrics"]
    lines = [f"{campaign['ok']} of {campaign['samples']} samples successful, "
             f"{campaign['failed']} failed ({campaign['sampling']}, seed {campaign['seed']}).",
             "",
             "| metric | p5 | p50 | p95 | min | max | mean |", "|---|---|---|---|---|---|---|"]
    for name, s in stats.items():
        lines.append(f"| `{name}` | " + " | ".join(f"{s[k]:.4g}" for k in
                                                    ("p5", "p50", "p95", "min", "max", "mean"))
                     + " |")
    return "\n".join(lines) + "\n"


def render(text: str, blocks: dict[str, str]) -> str:
    """``text`` with every generated block named in ``blocks`` replaced (others kept).

    Parameters
    ----------
    text : str
        A Markdown document with ``<!-- BEGIN GENERATED name -->`` …
        ``<!-- END GENERATED name -->`` blocks.
    blocks : dict of str to str
        Block name → its new content (placed between the two markers).
    """
    def replace(match):
        name = match.group(2)
        if name not in blocks:
            return match.group(0)
        return match.group(1) + blocks[name] + match.group(3)

    return _BLOCK.sub(replace, text)


# --------------------------------------------------------------------------- figures

def _window(time, columns, start, end):
    mask = (time >= start) & (time <= end)
    return time[mask], {k: np.asarray(v)[mask] for k, v in columns.items()}


def _error(run, trajectory_of):
    traj = trajectory_of(run["scenario"])
    ref = reference_positions(traj, run["time"])
    pos = np.stack([run["columns"][f"plant.{a}"] for a in "xyz"], axis=1)
    return np.linalg.norm(pos - ref, axis=1)


def figures(runs: dict[str, dict]) -> dict[str, bytes]:
    """The PNG figures of docs/tracking.md from the co-simulated runs (scenario → run).

    Parameters
    ----------
    runs : dict of str to dict
        Scenario file relative to ``scenarios/`` → :func:`run_case`'s result, for every
        scenario of :data:`TRACKING_CASES` and :data:`LIMIT_CASES`.

    Returns
    -------
    dict of str to bytes
        File name in docs/tracking/ (``figure-eight.png`` …) → PNG content.
    """
    from quadcosim.figures import figure_png
    from quadcosim.paper.figures import new_subplots  # Agg: no pyplot, no backend chosen
    from quadcosim.paper.metrics import reference_trajectory
    from quadcosim.paper.project import load

    @functools.cache  # each scenario loaded once for all the figures
    def trajectory_of(relative):
        return reference_trajectory(load(SCENARIOS / relative))

    def png(fig) -> bytes:
        fig.tight_layout()
        return figure_png(fig, dpi=90)

    out = {}
    # figure-eight: path and error, paper vs enhanced
    fig, (a1, a2) = new_subplots(1, 2, figsize=(11, 4.2))
    ref_run = runs["tracking/figure-eight-paper.toml"]
    traj = trajectory_of(ref_run["scenario"])
    ts = np.linspace(10, 40, 600)
    ref = reference_positions(traj, ts)
    a1.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    for key, label in (("tracking/figure-eight-paper.toml", "paper"),
                       ("tracking/figure-eight-enhanced.toml", "enhanced")):
        run = runs[key]
        t, c = _window(run["time"], run["columns"], 10, 40)
        a1.plot(c["plant.x"], c["plant.y"], lw=1, label=label)
        a2.plot(run["time"], 1e3 * _error(run, trajectory_of), lw=1, label=label)
    a1.set(xlabel="x (m)", ylabel="y (m)", title="figure-eight, t in [10, 40] s", aspect="equal")
    a1.legend()
    a2.set(xlabel="t (s)", ylabel="|position error| (mm)", ylim=(0, 160),
           title="3-D position error (moment steps at 5, 15, 25 s)")
    a2.legend()
    out["figure-eight.png"] = png(fig)

    # feed-forward error |E(ω)|
    fig, ax = new_subplots(figsize=(6.5, 4))
    w = np.geomspace(0.1, 10, 300)
    for label, esspc in (("paper (T = 0.2 s, no lead)", ESSPCParameters()),
                         ("enhanced (T = 0.1 s, lead 0.1 s)", ENHANCED)):
        ax.loglog(w, np.abs(enhanced.feedforward_error(w, esspc.sample_time,
                                                       esspc.feedforward_lead,
                                                       HinfParameters())), label=label)
    for x in (0.5, 0.6, 1.0, 1.2):
        ax.axvline(x, color="grey", lw=0.5, ls=":")
    ax.set(xlabel="path frequency ω (rad/s)", ylabel="|E(ω)|",
           title="share of the path acceleration the feed-forward misses")
    ax.legend()
    out["feedforward-error.png"] = png(fig)

    # limits: the figure-eight in rotor mode, three H∞ variants
    fig, axes = new_subplots(1, 3, figsize=(13, 3.8))
    for key, label in (("limits/figure-eight-rotor-unlimited.toml", "H∞ unsaturated"),
                       ("limits/figure-eight-rotor-windup.toml", "saturated, no anti-windup"),
                       ("limits/figure-eight-rotor.toml", "saturated + anti-windup")):
        run = runs[key]
        t, c = _window(run["time"], run["columns"], 0, 20)
        axes[0].plot(t, np.degrees(c["hinf.psi_d"] - c["plant.psi"]), lw=1, label=label)
        axes[1].plot(t, c["hinf.tau_psi"], lw=1, label=label)
        err = _error(run, trajectory_of)
        keep = run["time"] <= 20
        axes[2].semilogy(run["time"][keep], np.maximum(err[keep], 1e-5), lw=1, label=label)
    axes[0].set(xlabel="t (s)", ylabel="yaw error (deg)", ylim=(-60, 60))
    axes[1].set(xlabel="t (s)", ylabel="τ_ψ commanded (N·m)", ylim=(-0.5, 0.5))
    axes[2].set(xlabel="t (s)", ylabel="|position error| (m)")
    axes[2].legend(fontsize=8)
    fig.suptitle("enhanced figure-eight with rotor limits (0–4 N per rotor)")
    out["limits-antiwindup.png"] = png(fig)

    # step with and without the thrust/tilt QP
    fig, axes = new_subplots(1, 3, figsize=(13, 3.8))
    for key, label in (("limits/step-rotor.toml", "unconstrained"),
                       ("limits/step-rotor-qp.toml", "thrust/tilt QP")):
        run = runs[key]
        t, c = _window(run["time"], run["columns"], 0, 8)
        axes[0].plot(t, c["plant.x"], lw=1, label=f"x, {label}")
        axes[0].plot(t, c["plant.z"], lw=1, ls="--", label=f"z, {label}")
        axes[1].plot(t, c["mpc.U1"], lw=1, label=label)
        applied = np.max(np.stack([c[f"plant.rotor_thrust_{i}"] for i in range(1, 5)]), axis=0)
        needed = commanded_rotor_thrusts(t, c, 0.21, RotorLimits()).max(axis=1)
        axes[2].plot(t, needed, lw=1, label=f"commanded, {label}")
        axes[2].plot(t, applied, lw=1, ls="--", label=f"applied, {label}")
    axes[0].set(xlabel="t (s)", ylabel="position (m)")
    axes[0].legend(fontsize=8)
    axes[1].set(xlabel="t (s)", ylabel="U1 (N)")
    axes[1].legend(fontsize=8)
    axes[2].axhline(4.0, color="k", lw=0.5)
    axes[2].set(xlabel="t (s)", ylabel="largest rotor thrust (N)")
    axes[2].legend(fontsize=7)
    out["limits-step-qp.png"] = png(fig)

    # lost rotor
    fig, axes = new_subplots(1, 2, figsize=(11, 3.8))
    for key, label in (("limits/lost-rotor-half.toml", "rotor 1 at 50 %"),
                       ("limits/lost-rotor.toml", "rotor 1 lost")):
        run = runs[key]
        keep = (run["time"] >= 19) & (run["time"] <= 26)
        err = _error(run, trajectory_of)
        axes[0].semilogy(run["time"][keep], np.maximum(err[keep], 1e-5), lw=1, label=label)
        t, c = _window(run["time"], run["columns"], 19, 26)
        for i in range(1, 5):
            axes[1].plot(t, c[f"plant.rotor_thrust_{i}"], lw=1,
                         ls="-" if label == "rotor 1 at 50 %" else ":",
                         label=f"rotor {i}, {label}")
    axes[0].set(xlabel="t (s)", ylabel="|position error| (m)", title="fault at 20 s")
    axes[0].legend()
    axes[1].set(xlabel="t (s)", ylabel="applied rotor thrust (N)", ylim=(-0.2, 4.2))
    axes[1].legend(fontsize=6, ncol=2)
    out["limits-lost-rotor.png"] = png(fig)

    # wind
    fig, axes = new_subplots(1, 2, figsize=(11, 3.8))
    run = runs["tracking/helix-wind-enhanced.toml"]
    for a in "xyz":
        axes[0].plot(run["time"], run["columns"][f"wind.wind_{a}"], lw=0.8, label=f"wind {a}")
    axes[0].set(xlabel="t (s)", ylabel="wind (m/s)", title="mean 2 m/s + Dryden + gust at 20 s")
    axes[0].legend(fontsize=8)
    for key, label in (("tracking/helix-wind-paper.toml", "paper"),
                       ("tracking/helix-wind-enhanced.toml", "enhanced")):
        r = runs[key]
        axes[1].semilogy(r["time"], np.maximum(_error(r, trajectory_of), 1e-5), lw=1,
                         label=label)
    axes[1].set(xlabel="t (s)", ylabel="|position error| (m)", title="helix in wind")
    axes[1].legend()
    out["wind.png"] = png(fig)
    return out


# --------------------------------------------------------------------------- main

def generate(campaign: Path | None = None, workers: int = 2) -> tuple[dict[str, str],
                                                                       dict[str, bytes]]:
    """Every generated block of docs/tracking.md and every figure, from fresh runs.

    Parameters
    ----------
    campaign : Path, optional
        A ``campaign.json`` of ``quadcosim sweep`` for the ``campaign`` block; without it
        the block is not returned (and :func:`render` keeps the document's).
    workers : int
        Processes that co-simulate the scenarios in parallel.

    Returns
    -------
    blocks : dict of str to str
        Block name → Markdown (``tracking``, ``limits``, ``design``, ``analysis`` and
        perhaps ``campaign``).
    figures : dict of str to bytes
        File name → PNG content (:func:`figures`).
    """
    from quadcosim.paper.project import build_fmus

    build_fmus()  # once, before the worker processes use the FMUs
    names = [s for _, p, e in TRACKING_CASES for s in (p, e)] + [s for s, _ in LIMIT_CASES]
    with ProcessPoolExecutor(workers) as pool:
        runs = dict(zip(names, pool.map(run_case, names)))
    blocks = {
        "tracking": tracking_table([(label, runs[p]["figures"], runs[e]["figures"])
                                    for label, p, e in TRACKING_CASES]),
        "limits": limits_table([(s, what, runs[s]["figures"]) for s, what in LIMIT_CASES]),
        "design": design_table(design_study()),
        "analysis": analysis_table({"paper": enhanced.analyse(ClosedLoopConfig()),
                                    "enhanced": enhanced.analyse(
                                        dataclasses.replace(ClosedLoopConfig(),
                                                            esspc=ENHANCED))}),
    }
    if campaign is not None:
        blocks["campaign"] = campaign_table(json.loads(Path(campaign).read_text()))
    return blocks, figures(runs)


def main(argv: list[str] | None = None) -> int:
    """``python -m quadcosim.analysis.tracking``: rewrite docs/tracking.md and its figures.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (``--campaign JSON``); ``sys.argv[1:]`` if omitted.

    Returns
    -------
    int
        0 (the exit code).
    """
    from quadcosim.fileio import write_bytes_atomic, write_text_atomic

    parser = argparse.ArgumentParser(prog="python -m quadcosim.analysis.tracking",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", type=Path, metavar="JSON",
                        help="campaign.json of the enhanced figure-eight campaign")
    args = parser.parse_args(argv)
    blocks, pngs = generate(args.campaign)
    write_text_atomic(DOC, render(DOC.read_text(encoding="utf-8"), blocks))
    for name, data in pngs.items():
        write_bytes_atomic(FIGURES / name, data)
    print(f"updated {DOC} ({', '.join(blocks)}) and {len(pngs)} figures in {FIGURES}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
