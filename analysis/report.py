"""The linear stability report: compute every number, draw the figures, write md/html + JSON.

:func:`build_report` does the analysis and returns a :class:`Report` (numbers as a JSON-ready
dict, figures as PNG bytes); :func:`write_report` renders it and writes every file atomically.
Definitions are in ``docs/analysis.md`` and in the docstrings of
:mod:`quadcosim.analysis.esspc_loops` and :mod:`quadcosim.analysis.attitude`.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from quadcosim.fileio import write_bytes_atomic, write_text_atomic
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.metrics import tracking_metrics

from . import attitude as att
from . import enhanced, plots
from . import esspc_loops as es
from .criteria import (
    MAX_SENSITIVITY_PEAK,
    MIN_GAIN_MARGIN_DB,
    MIN_PHASE_MARGIN_DEG,
    MIN_STEP_SAFETY_FACTOR,
    MIN_TIME_SCALE_SEPARATION,
    verdict,
)
from .margins import Value, instability, json_ready, worst

#: Dominant closed-loop rates at hover from the table "Choice of the E-SSPC sample time T" in
#: docs/paper-notes.md (1/s, three decimals), cross-checked by the T sweep.
PAPER_NOTES_TABLE = {"T": [0.01, 0.05, 0.1, 0.2, 0.3, 0.5],
                     "height": [0.010, 0.066, 0.163, 0.358, 0.521, 0.741],
                     "xy": [0.016, 0.081, 0.168, 0.371, 0.604, 0.990]}

#: Sample times (s) at which the report re-runs the in-process scenario for the tracking RMSE.
RMSE_SAMPLE_TIMES = (0.05, 0.1, 0.2, 0.3, 0.5)


@dataclass
class ReportOptions:
    """What to analyse.

    Attributes
    ----------
    scenario : str
        Name of the scenario analysed.
    config : ClosedLoopConfig
        The closed loop of the scenario (tuning, plant, trajectory, steps):
        quadcosim.paper.inprocess.closed_loop_config of its file.
    variants : dict of str to 3 floats
        Robustness cases of the attitude loop: label → the plant's inertia (Ixx, Iyy, Izz;
        kg·m²), from the variant scenario files (default the paper's ±20 %).
    point : esspc_loops.OperatingPoint
        Operating point of the E-SSPC error models.
    gamma : float
        Design attenuation level γ of the H∞ loop (> ω_u).
    tilt_limit : float
        Largest tilt of the envelope grid (rad), < π/2.
    progress : bool
        Show a tqdm bar (it appears only after 2 s).
    """

    scenario: str = "paper"
    config: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    variants: dict = field(default_factory=dict)
    point: es.OperatingPoint | None = None
    gamma: float = att.DEFAULT_GAMMA
    tilt_limit: float = math.radians(80.0)
    progress: bool = True


@dataclass
class Report:
    """Numbers (``data``, JSON-ready) and figures (file name -> PNG bytes).

    Attributes
    ----------
    data : dict
        Every number of the report: the E-SSPC and attitude analyses, the multi-rate
        comparison and the verdicts; a number that may be undefined is a
        :class:`~quadcosim.analysis.margins.Value` (``report.json`` is
        :func:`~quadcosim.analysis.margins.json_ready` of it).
    figures : dict of str to bytes
        File name (``esspc_bode.png`` …) → PNG content.
    """

    data: dict
    figures: dict

    def markdown(self) -> str:
        """The report as Markdown (its figures referenced by file name)."""
        return render_markdown(self)

    def html(self, interactive: bool = False) -> str:
        """The report as one self-contained HTML page (the figures embedded; with
        ``interactive``, also the pole maps with plotly.js inline: :func:`render_html`)."""
        return render_html(self, interactive)

    def _repr_html_(self) -> str:  # shown as a page in a notebook
        return self.html()


def build_report(options: ReportOptions = ReportOptions()) -> Report:
    """Run the closed loop of the scenario, analyse both levels, draw the figures.

    The in-process closed loop is run once as given and once per sample time of
    :data:`RMSE_SAMPLE_TIMES`; the E-SSPC loops are analysed at the operating point, along
    the run, over the envelope and against T, the H∞ loop for the nominal and ±20 % inertia,
    continuous and sampled.

    Parameters
    ----------
    options : ReportOptions
        What to analyse (the paper's scenario by default).

    Returns
    -------
    Report
    """
    config = options.config
    esspc, hinf = config.esspc, config.hinf
    point = options.point or es.hover_point(esspc)
    stages = ["closed-loop run", "E-SSPC loops", "frozen-time along the run", "envelope",
              "sample-time sweep", "attitude loop", "sampled attitude loop", "figures"]
    bar = tqdm(total=len(stages), desc="report", unit="stage", delay=2.0, file=sys.stderr,
               disable=not options.progress)

    def advance(done: str):
        bar.update(1)
        upcoming = stages.index(done) + 1
        if upcoming < len(stages):
            bar.set_postfix_str(stages[upcoming])

    bar.set_postfix_str(stages[0])

    run = simulate(config)
    advance(stages[0])

    loops = {name: es.analyse_loop(name, esspc, point) for name in es.LOOPS}
    advance(stages[1])

    frozen = es.frozen_time_along_run(run.time, run.columns, esspc)
    attitude_run = att.attitude_along_run(run.time, run.columns, hinf, options.gamma)
    advance(stages[2])

    mg = esspc.m * esspc.g
    grid = es.envelope_grid(esspc, np.linspace(0.1 * mg, 3.0 * mg, 59),
                            np.linspace(0.0, options.tilt_limit, 41))
    advance(stages[3])

    sample_times = np.unique(np.concatenate([np.geomspace(0.005, 1.0, 60),
                                             PAPER_NOTES_TABLE["T"], [esspc.sample_time]]))
    sweep = es.sample_time_sweep(esspc, es.hover_point(esspc), sample_times)
    table_check = {name: [-es.dominant_rate(name, esspc, es.hover_point(esspc), T)
                          for T in PAPER_NOTES_TABLE["T"]] for name in es.LOOPS}
    # the criterion that picked T: the scenario's tracking RMSE, re-run at each sample time
    tracking_rmse = {}
    for T in RMSE_SAMPLE_TIMES:
        variant = dataclasses.replace(config, esspc=dataclasses.replace(esspc, sample_time=T))
        result = simulate(variant)
        tracking_rmse[T] = tracking_metrics(result.time, result.columns, variant.trajectory,
                                            variant.disturbances)["position"]["rmse_3d_m"]
    advance(stages[4])

    rho = att.rho_for_gamma(hinf, options.gamma)
    plant = config.plant
    inertia = {"nominal": (plant.Ixx, plant.Iyy, plant.Izz), **options.variants}
    cases = [att.attitude_case(hinf, label, gamma=options.gamma, plant_inertia=value)
             for label, value in inertia.items()]
    analytic = att.analytic_poles(hinf)
    nominal_poles = cases[0].poles
    pole_error = att.max_relative_root_distance(nominal_poles, analytic)
    advance(stages[5])

    scales = {case.label: case.plant_inertia for case in cases}
    largest = {label: att.largest_stable_step(hinf, plant_inertia=inertia)
               for label, inertia in scales.items()}
    steps = np.linspace(0.2e-3, 6e-3, 200)
    radii = {label: np.array([att.sampled_spectral_radius(hinf, h, plant_inertia=inertia)
                              for h in steps]) for label, inertia in scales.items()}
    run_step_radius = {label: att.sampled_spectral_radius(hinf, config.step, plant_inertia=i)
                       for label, i in scales.items()}
    advance(stages[6])

    # -- numbers -------------------------------------------------------------------------
    visited = {"U1_min": float(frozen.U1.min()), "U1_max": float(frozen.U1.max()),
               "tilt_deg_max": float(np.degrees(np.max(np.arccos(
                   np.cos(frozen.phi) * np.cos(frozen.theta)))))}
    worst_run = {name: frozen.worst(name) for name in es.LOOPS}
    attitude_slowest = float(max(np.max(c.poles.real) for c in cases))
    xy_wn = loops["xy"].fastest_natural_frequency
    attitude_wn_slowest = float(min(abs(p) for p in nominal_poles))
    data = {
        "scenario": options.scenario,
        "esspc": {
            "parameters": {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in vars(esspc).items()},
            "operating_point": vars(point),
            "loops": {name: a.to_json() for name, a in loops.items()},
            "along_run": {"instants": len(frozen.time), "sample_time_s": esspc.sample_time,
                          "worst": worst_run, "visited": visited},
            "envelope": {"U1_range_N": [float(grid.thrust[0]), float(grid.thrust[-1])],
                         "tilt_range_deg": [0.0, math.degrees(options.tilt_limit)],
                         "grid": [len(grid.tilt), len(grid.thrust)],
                         "worst": grid.worst(),
                         "worst_height_over_tilt": float(grid.radius_height.max()),
                         "worst_xy_over_thrust": float(grid.radius_xy.max())},
            "sample_time_sweep": {"T_s": sample_times.tolist(),
                                  "decay_rate_per_s": {k: (-v).tolist()
                                                       for k, v in sweep.items()},
                                  "default_T_s": esspc.sample_time,
                                  "paper_notes_table": PAPER_NOTES_TABLE,
                                  "recomputed_at_table_T": table_check,
                                  "tracking_rmse_m": {str(T): r
                                                      for T, r in tracking_rmse.items()}},
        },
        "attitude": {
            "parameters": dict(vars(hinf), kd=hinf.kd, ki=hinf.ki),
            "gamma": options.gamma, "rho": rho,
            "z_definition": "z = diag(w1 I, w2 I, w3 I, wu I) [x_hat; u], x_hat = (deta - deta_d,"
                            " eta - eta_d, int(eta - eta_d)), u = -R^-1 T x_hat, "
                            "T = rho [I, kd I, ki I], disturbance omega = rho tau_d",
            "analytic_poles": [{"re": float(p.real), "im": float(p.imag)}
                               for p in np.sort_complex(analytic)],
            "max_relative_pole_error_vs_analytic": pole_error,
            "cases": [c.to_json() for c in cases],
            "sampled": {"largest_stable_step_s": largest,
                        "run_step_s": config.step,
                        "spectral_radius_at_run_step": run_step_radius},
            "along_run": {"points": len(attitude_run["time"]),
                          "slowest_pole_re_max": float(attitude_run["slowest"].max()),
                          "fastest_pole_re_max": float(attitude_run["fastest"].max()),
                          "hinf_norm_max": Value.of(
                              attitude_run["hinf_z"].max(),
                              "loop unstable at an instant of the run")},
        },
        "multi_rate": {"xy_natural_frequency_rad_s": xy_wn,
                       "attitude_slowest_natural_frequency_rad_s": attitude_wn_slowest,
                       "separation": enhanced.separation(attitude_wn_slowest, xy_wn),
                       "mpc_sample_time_s": esspc.sample_time, "attitude_step_s": config.step},
    }

    # -- verdicts ------------------------------------------------------------------------
    verdicts = [_esspc_verdict(a, worst_run[name]["spectral_radius"]) for name, a in loops.items()]
    nominal = cases[0]
    unstable = [f"{c.label}: {c.instability}" for c in cases if c.instability]
    detail = not unstable  # with an unstable case, the reason is given once, at the end
    verdicts.append(verdict(
        "H∞ attitude (continuous)",
        attitude_slowest < 0 and nominal.hinf_z.at_most(options.gamma * (1 + 1e-6)),
        f"all poles in Re s < 0 for nominal and ±20 % inertia; nominal ‖T_zω‖∞ ≤ γ = "
        f"{options.gamma:g}",
        f"slowest Re s = {attitude_slowest:.3f} 1/s; ‖T_zω‖∞ = "
        + ", ".join(f"{c.hinf_z.text('.4f', '', detail)} ({c.label})" for c in cases)
        + ("" if detail else "; " + "; ".join(unstable))))
    smallest = worst(largest.values())
    verdicts.append(verdict(
        "H∞ attitude (sampled)", smallest.at_least(config.step * MIN_STEP_SAFETY_FACTOR),
        f"run step × {MIN_STEP_SAFETY_FACTOR:g} ≤ largest stable step (worst inertia case)",
        f"h = {config.step * 1e3:g} ms, largest stable "
        + ", ".join(f"{v.scaled(1e3).text('.3f', ' ms')} ({k})" for k, v in largest.items())))
    separation = data["multi_rate"]["separation"]
    verdicts.append(verdict(
        "cascade / multi-rate", separation.at_least(MIN_TIME_SCALE_SEPARATION),
        f"slowest attitude natural frequency ≥ {MIN_TIME_SCALE_SEPARATION:g} × the x–y loop's",
        f"{attitude_wn_slowest:.2f} rad/s vs {xy_wn.text('.3f', ' rad/s')} "
        f"(× {separation.text('.1f')}); T = {esspc.sample_time:g} s, "
        f"h = {config.step * 1e3:g} ms"))
    data["loops_as_closed"] = enhanced.analyse(config)
    verdicts += data["loops_as_closed"]["verdicts"]
    data["verdicts"] = verdicts

    # -- figures -------------------------------------------------------------------------
    angle_systems = {c.label: att.torque_to_angle_error(hinf, plant_inertia=c.plant_inertia)
                     for c in cases}
    z_systems = {c.label: att.disturbance_to_z(hinf, options.gamma,
                                               plant_inertia=c.plant_inertia) for c in cases}
    attitude_run_ratio = dict(attitude_run, hinf_z=attitude_run["hinf_z"] / options.gamma)
    figures = {
        "esspc_pole_zero.png": plots.esspc_pole_zero(loops),
        "esspc_bode.png": plots.esspc_bode(loops),
        "esspc_step.png": plots.esspc_steps(loops),
        "spectral_radius_along_run.png": plots.spectral_radius_along_run(frozen,
                                                                         attitude_run_ratio),
        "envelope.png": plots.envelope(grid, visited),
        "sample_time_sweep.png": plots.sample_time_sweep(sample_times, sweep,
                                                         esspc.sample_time, PAPER_NOTES_TABLE,
                                                         tracking_rmse),
        "attitude_poles.png": plots.attitude_poles(cases, analytic),
        "attitude_sigma.png": plots.attitude_sigma(z_systems, options.gamma, angle_systems,
                                                     {c.label: c.hinf_z for c in cases}),
        "attitude_sampled.png": plots.attitude_sampled(steps, radii, largest, config.step),
    }
    advance(stages[7])
    bar.close()
    return Report(data, figures)


def _esspc_verdict(a: es.LoopAnalysis, run_worst_radius: float) -> dict:
    """The verdict of one E-SSPC loop at the operating point and along the run.

    Parameters
    ----------
    a : esspc_loops.LoopAnalysis
        The loop at the operating point.
    run_worst_radius : float
        Its largest spectral radius along the run (dimensionless).
    """
    gm_db = worst(m["gain_margin_upper_db"] for m in a.margins)
    pm = worst(m["phase_margin_deg"] for m in a.margins)
    unstable = [f"{where}: {reason}" for where, reason in (
        ("at the operating point", a.instability),
        ("along the run", instability(run_worst_radius))) if reason]
    passed = (not unstable and a.controllability_rank == a.plant.A.shape[0]
              and gm_db.at_least(MIN_GAIN_MARGIN_DB) and pm.at_least(MIN_PHASE_MARGIN_DEG)
              and a.sensitivity_peak.at_most(MAX_SENSITIVITY_PEAK))
    detail = a.instability is None  # an unstable loop's reason is given once, at the end
    return verdict(
        f"E-SSPC {a.loop}", passed,
        f"controllable; spectral radius < 1 at the operating point and along the run; "
        f"GM ≥ {MIN_GAIN_MARGIN_DB:g} dB, PM ≥ {MIN_PHASE_MARGIN_DEG:g}°, "
        f"Ms ≤ {MAX_SENSITIVITY_PEAK:g}",
        f"ρ = {a.spectral_radius:.4f} (run worst {run_worst_radius:.4f}), "
        f"GM {gm_db.text('.1f', ' dB', detail)}, PM {pm.text('.1f', '°', detail)}, "
        f"Ms {a.sensitivity_peak.text('.2f', '', detail)}"
        + ("; " + "; ".join(unstable) if unstable else ""))


# -- rendering -----------------------------------------------------------------------------

def _fmt_pole(p: dict) -> str:
    re, im = p["re"], p["im"]
    return f"{re:.4f}" if abs(im) < 1e-12 else f"{re:.4f} {'+' if im >= 0 else '−'} {abs(im):.4f}j"


def _gain_margin_cell(m: dict) -> str:
    """``6.66 dB (×2.15)``, or the undefined upper gain margin with its reason."""
    db, factor = m["gain_margin_upper_db"], m["gain_margin_upper"]
    if db.defined:
        return f"{db.number:.2f} dB (×{factor.number:.3g})"
    return db.text(".2f", " dB")


def _phase_margin_cell(m: dict) -> str:
    """``58.6° at 4.84 rad/s``, or the undefined phase margin with its reason."""
    pm, w = m["phase_margin_deg"], m["gain_crossover_rad_s"]
    if pm.defined and w.defined:
        return f"{pm.number:.1f}° at {w.number:.3g} rad/s"
    return pm.text(".1f", "°")


def _sections(report: Report) -> list:
    """The report as a list of ("h2"|"p"|"table"|"img", payload), shared by md and html."""
    d = report.data
    e, a = d["esspc"], d["attitude"]
    out = [("h1", f"Linear stability report — scenario '{d['scenario']}'"),
           ("p", "Raffo, Ortega, Rubio (IFAC 2008): E-SSPC path tracking with a nonlinear "
                 "H∞ attitude loop. Definitions: docs/analysis.md. All numbers are in "
                 "report.json.")]
    out.append(("h2", "Verdicts"))
    out.append(("table", (["loop", "verdict", "criterion", "value"],
                          [[v["loop"], v["verdict"], v["criterion"], v["value"]]
                           for v in d["verdicts"]])))
    op = e["operating_point"]
    out.append(("h2", "E-SSPC error loops (eqs. 21–27)"))
    out.append(("p", f"Operating point U1 = {op['U1']:.4g} N, φ = {op['phi']:.4g} rad, "
                     f"θ = {op['theta']:.4g} rad, T = {e['parameters']['sample_time']:g} s. "
                     "The unconstrained receding-horizon law is the state feedback "
                     "ũ = −K x̃ (plus the unit feed-forward u = u_ref + ũ)."))
    rows = []
    for name, loop in e["loops"].items():
        m = min(loop["margins"], key=lambda x: x["gain_margin_upper"].rank)
        rows.append([name, str(np.round(np.array(loop["state_feedback_K"]), 5).tolist()),
                     f"{loop['controllability']['rank']}/{loop['controllability']['states']}"
                     f", cond {loop['controllability']['condition_number']:.3g}",
                     ", ".join(_fmt_pole(p) for p in loop["poles"]),
                     f"{loop['spectral_radius']:.5f}", loop["dominant_rate_per_s"].text(".4f"),
                     _gain_margin_cell(m), _phase_margin_cell(m),
                     loop["sensitivity_peak"].text(".3f")])
    out.append(("table", (["loop", "K", "ctrb rank", "closed-loop poles (z)", "ρ",
                           "ln ρ/T (1/s)", "GM", "PM", "Ms"], rows)))
    rows = []
    for name, loop in e["loops"].items():
        for p in loop["poles"]:
            rows.append([name, _fmt_pole(p), f"{p['abs']:.5f}", p["rate_per_s"].text(".4f"),
                         p["natural_frequency_rad_s"].text(".4f"), p["damping"].text(".4f")])
    out.append(("table", (["loop", "pole z", "|z|", "ln|z|/T (1/s)", "ω_n (rad/s)", "ζ"], rows)))
    rows = [[name, s["RiseTime"].text(".2f"), s["SettlingTime"].text(".2f"),
             s["Overshoot"].text(".1f")]
            for name, s in ((n, lp["step_info"]) for n, lp in e["loops"].items())]
    out.append(("table", (["loop", "rise time (s)", "settling 2 % (s)", "overshoot (%)"], rows)))
    out += [("img", "esspc_pole_zero.png"), ("img", "esspc_bode.png"),
            ("img", "esspc_step.png")]
    out.append(("h2", "Frozen-time analysis along the run and over the envelope"))
    w = e["along_run"]["worst"]
    env = e["envelope"]
    out.append(("p", f"Along the recorded run ({e['along_run']['instants']} MPC instants): "
                     f"worst spectral radius height {w['height']['spectral_radius']:.5f} at "
                     f"t = {w['height']['time_s']:.1f} s, x–y {w['xy']['spectral_radius']:.5f} "
                     f"at t = {w['xy']['time_s']:.1f} s. Over the envelope U1 ∈ "
                     f"[{env['U1_range_N'][0]:.3g}, {env['U1_range_N'][1]:.3g}] N × tilt ∈ "
                     f"[0, {env['tilt_range_deg'][1]:.0f}]°: worst "
                     f"{env['worst']['spectral_radius']:.5f} ({env['worst']['loop']} loop at "
                     f"U1 = {env['worst']['U1_N']:.3g} N, tilt "
                     f"{math.degrees(env['worst']['tilt_rad']):.0f}°); "
                     + ("the loops stay stable but slow down at low thrust (x–y) and large "
                        "tilt (height)." if env["worst"]["spectral_radius"] < 1 else
                        "a loop is not asymptotically stable in the envelope.")))
    out += [("img", "spectral_radius_along_run.png"), ("img", "envelope.png")]
    out.append(("h2", "Multi-rate view: the E-SSPC sample time"))
    sw = e["sample_time_sweep"]
    rows = [[f"{T:g}", f"{sw['paper_notes_table']['height'][i]:.3f}",
             f"{sw['recomputed_at_table_T']['height'][i]:.4f}",
             f"{sw['paper_notes_table']['xy'][i]:.3f}",
             f"{sw['recomputed_at_table_T']['xy'][i]:.4f}"]
            for i, T in enumerate(sw["paper_notes_table"]["T"])]
    out.append(("table", (["T (s)", "height, notes", "height, here", "x–y, notes", "x–y, here"],
                          rows)))
    mr = d["multi_rate"]
    decay = {name: e["loops"][name]["dominant_rate_per_s"].scaled(-1.0).text(".3f")
             for name in es.LOOPS}
    out.append(("p", f"The decay rate grows roughly in proportion to T because the horizon "
                     f"N2·T grows with it; the default T = {sw['default_T_s']:g} s gives "
                     f"{decay['height']} 1/s (height) and "
                     f"{decay['xy']} 1/s (x–y). The x–y loop's "
                     f"natural frequency {mr['xy_natural_frequency_rad_s'].text('.3f', ' rad/s')} "
                     f"is {mr['separation'].text('.1f', '×')} below the attitude loop's slowest "
                     f"({mr['attitude_slowest_natural_frequency_rad_s']:.2f} rad/s)."))
    out.append(("img", "sample_time_sweep.png"))
    out.append(("h2", "Nonlinear H∞ attitude loop (eqs. 34–41), linearised"))
    p = a["parameters"]
    out.append(("p", f"ω₁ = {p['w1']:g}, ω₂ = {p['w2']:g}, ω₃ = {p['w3']:g}, ω_u = {p['wu']:g}: "
                     f"k_d = {p['kd']:.4f} 1/s, k_i = {p['ki']:.4f} 1/s². Design γ = "
                     f"{a['gamma']:g} ⇒ ρ = {a['rho']:.5f}. z: {a['z_definition']}. Poles at "
                     f"hover match the analytic factorisation to "
                     f"{a['max_relative_pole_error_vs_analytic']:.1e} (relative)."))
    rows = [[c["label"], ", ".join(_fmt_pole(x) for x in c["poles"]),
             c["hinf_norm_omega_to_z"].text(".5f"), c["hinf_peak_frequency_rad_s"].text(".3g"),
             c["hinf_norm_tau_to_angle_error_rad_per_Nm"].text(".5f"),
             a["sampled"]["largest_stable_step_s"][c["label"]].scaled(1e3).text(".3f")]
            for c in a["cases"]]
    out.append(("table", (["case", "poles (1/s)", "‖T_zω‖∞", "at ω (rad/s)",
                           "‖τ_d→e‖∞ (rad/N·m)", "largest stable step (ms)"], rows)))
    ar = a["along_run"]
    out.append(("p", f"Along the run (matched model, frozen η and η̇, {ar['points']} points): "
                     f"slowest pole Re s ≤ {ar['slowest_pole_re_max']:.4f} 1/s, "
                     f"‖T_zω‖∞ ≤ {ar['hinf_norm_max'].text('.5f')}."))
    out += [("img", "attitude_poles.png"), ("img", "attitude_sigma.png"),
            ("img", "attitude_sampled.png")]
    out += enhanced.report_sections(d["loops_as_closed"])
    return out


def render_markdown(report: Report) -> str:
    """The report as Markdown: headings, paragraphs, pipe tables, and the figures as
    images referring to their PNG files beside it.

    Parameters
    ----------
    report : Report
        The numbers and figures of :func:`build_report`.
    """
    lines = []
    for kind, payload in _sections(report):
        if kind == "h1":
            lines += [f"# {payload}", ""]
        elif kind == "h2":
            lines += [f"## {payload}", ""]
        elif kind == "p":
            lines += [payload, ""]
        elif kind == "img":
            lines += [f"![{payload}]({payload})", ""]
        else:
            header, rows = payload
            lines.append("| " + " | ".join(h.replace("|", "\\|") for h in header) + " |")
            lines.append("|" + "---|" * len(header))
            lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"
                      for row in rows]
            lines.append("")
    return "\n".join(lines)


def _number(value) -> float:
    """A pole coordinate or property as a float (a Value's number; NaN when undefined)."""
    if isinstance(value, Value):
        value = value.number
    return math.nan if value is None else float(value)


def _pole_hover(poles: list, plane: str) -> list[str]:
    """One hover text per pole: its value and, where the report has them, |z|, the rate,
    the natural frequency and the damping."""
    texts = []
    for p in poles:
        re, im = _number(p["re"]), _number(p["im"])
        lines = [f"{plane} = {re:.6g} {'+' if im >= 0 else '−'} {abs(im):.6g}j"]
        for key, label, unit in (("abs", "|z|", ""), ("rate_per_s", "rate", " 1/s"),
                                 ("natural_frequency_rad_s", "ω_n", " rad/s"),
                                 ("damping", "ζ", "")):
            if key in p and math.isfinite(_number(p[key])):
                lines.append(f"{label} = {_number(p[key]):.6g}{unit}")
        texts.append("<br>".join(lines))
    return texts


#: Colours and markers of the interactive pole maps, by loop or case.
POLE_STYLES = (("#1f77b4", "x"), ("#d62728", "cross"), ("#2ca02c", "diamond"),
               ("#9467bd", "circle-open"), ("#ff7f0e", "square-open"))


def _pole_trace(name: str, poles: list, plane: str, style: int) -> dict:
    colour, symbol = POLE_STYLES[style % len(POLE_STYLES)]
    return {"type": "scatter", "mode": "markers", "name": name,
            "x": [_number(p["re"]) for p in poles], "y": [_number(p["im"]) for p in poles],
            "text": _pole_hover(poles, plane), "hovertemplate": f"{name}<br>%{{text}}"
                                                                "<extra></extra>",
            "marker": {"color": colour, "symbol": symbol, "size": 11,
                       "line": {"width": 2, "color": colour}}}


def _esspc_pole_map(page, data: dict) -> None:
    """The E-SSPC loops' closed-loop poles in the z-plane with the unit circle: zoom near
    z = 1 where they sit, hover for |z|, the rate and the damping."""
    angle = np.linspace(0.0, 2.0 * math.pi, 361)
    traces = [{"type": "scatter", "mode": "lines", "name": "unit circle",
               "x": np.cos(angle).tolist(), "y": np.sin(angle).tolist(), "hoverinfo": "skip",
               "line": {"color": "#999", "width": 1}}]
    style = 0
    for name, loop in data["esspc"]["loops"].items():
        traces.append(_pole_trace(f"{name} loop (design point)", loop["poles"], "z", style))
        style += 1
    closed = data.get("loops_as_closed", {})
    for name, loop in closed.get("loops", {}).items():
        traces.append(_pole_trace(f"{name} loop as closed ({closed.get('mode', '')})",
                                  loop["poles"], "z", style))
        style += 1
    layout = {"title": {"text": "E-SSPC closed-loop poles (z-plane): drag to zoom near z = 1"},
              "xaxis": {"title": {"text": "Re z"}, "range": [-1.15, 1.15], "zeroline": True},
              "yaxis": {"title": {"text": "Im z"}, "range": [-1.15, 1.15],
                        "scaleanchor": "x", "zeroline": True},
              "hovermode": "closest", "margin": {"l": 60, "r": 20, "t": 50, "b": 50},
              "legend": {"x": 0.01, "y": 0.01, "bgcolor": "rgba(255,255,255,0.8)"}}
    page.figure("esspc-poles", traces, layout, 560)


def _attitude_pole_map(page, data: dict) -> None:
    """The attitude loop's poles in the s-plane for each inertia case (they span three
    decades: zoom on the slow ones)."""
    traces = [_pole_trace(case["label"], case["poles"], "s", i)
              for i, case in enumerate(data["attitude"]["cases"])]
    layout = {"title": {"text": "Attitude loop poles (s-plane), each inertia case: drag to zoom"},
              "xaxis": {"title": {"text": "Re s (1/s)"}, "zeroline": True},
              "yaxis": {"title": {"text": "Im s (1/s)"}, "zeroline": True},
              "hovermode": "closest", "margin": {"l": 60, "r": 20, "t": 50, "b": 50}}
    page.figure("attitude-poles", traces, layout, 460)


#: Interactive figures placed after a PNG figure of the interactive page.
INTERACTIVE_AFTER = {"esspc_pole_zero.png": _esspc_pole_map,
                     "attitude_poles.png": _attitude_pole_map}


def render_html(report: Report, interactive: bool = False) -> str:
    """The report as one self-contained HTML page (figures embedded as base64 PNG).

    Parameters
    ----------
    report : Report
        The numbers and figures of :func:`build_report`.
    interactive : bool
        Also interactive pole maps (z-plane of the E-SSPC loops, s-plane of the attitude
        loop: zoom, hover for each pole's value, rate and damping) after their PNG figures,
        with plotly.js inline (:mod:`quadcosim.pages`; about 5 MB more, still one file that
        needs no network). ``quadcosim report --format html`` writes this one.
    """
    style = ("body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:1em 0;font-size:0.85em}"
             "td,th{border:1px solid #ccc;padding:3px 6px;vertical-align:top}"
             "th{background:#f0f0f0}img{max-width:100%}.PASS{color:#070;font-weight:bold}"
             ".FAIL{color:#b00;font-weight:bold}")
    title = f"quadcosim report {report.data['scenario']}"
    page = None
    if interactive:
        from quadcosim.pages import Page

        page = Page(title, style=style)
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
             f"<title>{html.escape(title)}</title>", f"<style>{style}</style></head><body>"]
    for kind, payload in _sections(report):
        if kind in ("h1", "h2"):
            parts.append(f"<{kind}>{html.escape(payload)}</{kind}>")
        elif kind == "p":
            parts.append(f"<p>{html.escape(payload)}</p>")
        elif kind == "img":
            encoded = base64.b64encode(report.figures[payload]).decode("ascii")
            parts.append(f"<figure><img alt='{payload}' src='data:image/png;base64,{encoded}'>"
                         f"<figcaption>{payload}</figcaption></figure>")
            if page is not None and payload in INTERACTIVE_AFTER:
                page.add_html("\n".join(parts[3:]))
                del parts[3:]
                INTERACTIVE_AFTER[payload](page, report.data)
        else:
            header, rows = payload
            parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header)
                         + "</tr>")
            for row in rows:
                cells = "".join(
                    f"<td class='{c}'>{html.escape(str(c))}</td>" if c in ("PASS", "FAIL")
                    else f"<td>{html.escape(str(c))}</td>" for c in row)
                parts.append(f"<tr>{cells}</tr>")
            parts.append("</table>")
    if page is not None:
        page.add_html("\n".join(parts[3:]))
        return page.html()
    parts.append("</body></html>")
    return "\n".join(parts)


def render_json(report: Report) -> str:
    """``report.json``: the numbers, indented by 2, with a final newline; an undefined value
    is ``null`` with its ``…_reason`` (:func:`~quadcosim.analysis.margins.json_ready`), and
    the text is strict JSON (no NaN or Infinity).

    Parameters
    ----------
    report : Report
        The numbers and figures of :func:`build_report`.

    Raises
    ------
    ValueError
        A non-finite number that is not a Value (a defect: it would be invalid JSON).
    """
    return json.dumps(json_ready(report.data), indent=2, allow_nan=False) + "\n"


def write_report(report: Report, out_dir: Path, fmt: str = "md") -> list[Path]:
    """Write the figures, report.md or report.html and report.json into ``out_dir``.

    Every file is written atomically; the folder is created if missing.

    Parameters
    ----------
    report : Report
        The numbers and figures of :func:`build_report`.
    out_dir : Path
        Destination folder.
    fmt : {"md", "html"}
        ``html`` writes ``report.html`` (with the interactive pole maps:
        :func:`render_html`); any other value ``report.md``.

    Returns
    -------
    list of Path
        The files written: the figures, the rendered report, then ``report.json``.
    """
    out_dir = Path(out_dir)
    written = []
    for name, png in report.figures.items():
        write_bytes_atomic(out_dir / name, png)
        written.append(out_dir / name)
    if fmt == "html":
        path = out_dir / "report.html"
        write_text_atomic(path, render_html(report, interactive=True))
    else:
        path = out_dir / "report.md"
        write_text_atomic(path, render_markdown(report))
    written.append(path)
    write_text_atomic(out_dir / "report.json", render_json(report))
    written.append(out_dir / "report.json")
    return written
