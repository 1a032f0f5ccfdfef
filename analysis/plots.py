"""Figures of the stability report, each returned as PNG bytes (matplotlib, drawn by Agg).

Every function takes the analysis results (no recomputation of the control design) and
returns the encoded image, so that the report writer can store it atomically or embed it.

The figures are standalone Figures on an Agg canvas
(:func:`quadcosim.paper.figures.new_subplots`), each drawn in the report's :data:`STYLE`
(``matplotlib.rc_context``): neither the caller's backend nor its ``rcParams`` change.
"""

from __future__ import annotations

import math

import control
import matplotlib
import numpy as np

from quadcosim.figures import DPI, figure_png
from quadcosim.paper.figures import new_subplots

#: The report's figure style (matplotlib rcParams), in force while each figure is drawn.
STYLE = {"figure.dpi": DPI, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9,
         "axes.titlesize": 10, "legend.fontsize": 8}

LOOP_TITLES = {"height": "height loop (eq. 22)", "xy": "x–y loop (eq. 23), x channel"}
LOOP_COLOURS = {"height": "tab:blue", "xy": "tab:orange"}
CASE_COLOURS = {"nominal": "black", "inertia +20%": "tab:red", "inertia -20%": "tab:green"}


def _png(fig) -> bytes:
    fig.tight_layout()
    return figure_png(fig)


@matplotlib.rc_context(STYLE)
def esspc_pole_zero(loops: dict) -> bytes:
    """z-plane: open-loop poles, zeros of L(z) and closed-loop poles, full and zoomed.

    Parameters
    ----------
    loops : dict of str to LoopAnalysis
        ``height`` and ``xy`` → :func:`quadcosim.analysis.esspc_loops.analyse_loop`'s
        result; one column of the figure per loop (the x channel of the x–y loop).
    """
    fig, axes = new_subplots(2, 2, figsize=(9, 8))
    circle = np.exp(1j * np.linspace(0, 2 * math.pi, 400))
    for column, (name, analysis) in enumerate(loops.items()):
        L = analysis.loop_transfer
        # channel 0 only, minimal: the x–y model's y states are not seen from the x input
        # and would show up as cancelling pole-zero pairs at z = 1
        L0 = control.minreal(control.ss(L.A, L.B[:, [0]], L.C[[0]], L.D[[0]][:, [0]], dt=L.dt),
                             verbose=False)
        open_poles, zeros = control.poles(L0), control.zeros(L0)
        if L.B.shape[1] > 1:  # closed-loop poles of the x channel (both axes are identical)
            closed = np.linalg.eigvals(L.A[:2, :2] - L.B[:2, [0]] @ analysis.gain[[0], :2])
        else:
            closed = analysis.poles
        for row, ax in enumerate(axes[:, column]):
            ax.plot(circle.real, circle.imag, color="grey", lw=0.8)
            ax.plot(open_poles.real, open_poles.imag, "x", color="grey", ms=9,
                    label="open-loop poles (z = 1)")
            if len(zeros):
                ax.plot(zeros.real, zeros.imag, "o", mfc="none", color="tab:purple", ms=8,
                        label="zeros of L(z)")
            ax.plot(closed.real, closed.imag, "x", color=LOOP_COLOURS[name], ms=10, mew=2,
                    label="closed-loop poles")
            ax.set_aspect("equal")
            ax.set_xlabel("Re z")
            ax.set_ylabel("Im z")
            if row == 0:
                ax.set_xlim(-1.15, 1.15)
                ax.set_ylim(-1.15, 1.15)
                ax.set_title(f"{LOOP_TITLES[name]}: unit circle, T = {L.dt:g} s")
                ax.legend(loc="lower left")
            else:
                ax.set_xlim(0.75, 1.05)
                ax.set_ylim(-0.16, 0.16)
                ax.set_title(f"zoom near z = 1 (spectral radius {analysis.spectral_radius:.4f})")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def esspc_bode(loops: dict) -> bytes:
    """Bode plot of L(z) broken at the plant input (loop-at-a-time) and |S| for both loops.

    Parameters
    ----------
    loops : dict of str to LoopAnalysis
        Loop name → its analysis; the first input channel of each is drawn (the other
        closed), from 0.01 rad/s to the Nyquist frequency π/T.
    """
    fig, axes = new_subplots(3, 1, figsize=(8, 8.5), sharex=True)
    for name, analysis in loops.items():
        L = analysis.loop_transfer
        T = L.dt
        w = np.geomspace(1e-2, math.pi / T, 600)
        L0 = control.ss(L.A, L.B[:, [0]], L.C[[0]], 0.0, dt=T)
        if L.B.shape[1] > 1:  # other channel closed
            A = L.A - L.B[:, 1:] @ analysis.gain[1:]
            L0 = control.ss(A, L.B[:, [0]], analysis.gain[[0]], 0.0, dt=T)
        response = L0(np.exp(1j * w * T))
        response = np.asarray(response).ravel()
        mag_db = 20 * np.log10(np.abs(response))
        phase = np.degrees(np.unwrap(np.angle(response)))
        margin = analysis.margins[0]
        colour = LOOP_COLOURS[name]
        label = (f"{LOOP_TITLES[name]}: PM {margin['phase_margin_deg'].text('.1f', '°', False)}, "
                 f"GM {margin['gain_margin_upper_db'].text('.1f', ' dB', False)}")
        axes[0].semilogx(w, mag_db, color=colour, label=label)
        axes[1].semilogx(w, phase, color=colour)
        sensitivity = 1.0 / np.abs(1.0 + response)
        Ms = analysis.sensitivity_peak
        peak = (f"peak {20 * math.log10(Ms.number):.1f} dB (Ms = {Ms.number:.2f})" if Ms.defined
                else f"Ms = {Ms.text(reason=False)}")
        axes[2].semilogx(w, 20 * np.log10(sensitivity), color=colour, label=f"{name}: {peak}")
        wc = margin["gain_crossover_rad_s"].number
        if wc:
            axes[0].axvline(wc, color=colour, ls=":", lw=1)
            axes[1].axvline(wc, color=colour, ls=":", lw=1)
    axes[0].axhline(0, color="grey", lw=0.8)
    axes[1].axhline(-180, color="grey", lw=0.8)
    axes[2].axhline(0, color="grey", lw=0.8)
    axes[2].axhline(6, color="tab:red", lw=0.8, ls="--", label="Ms = 2 (6 dB) criterion")
    axes[0].set_ylabel("|L| (dB)")
    axes[1].set_ylabel("∠L (deg)")
    axes[2].set_ylabel("|S| = |1/(1+L)| (dB)")
    axes[2].set_xlabel("frequency (rad/s), up to the Nyquist frequency π/T")
    axes[0].set_title("E-SSPC loops broken at the plant input (dotted: gain crossover)")
    axes[0].legend()
    axes[2].legend()
    return _png(fig)


@matplotlib.rc_context(STYLE)
def esspc_steps(loops: dict) -> bytes:
    """Position response to a unit reference-position step (error feedback only).

    Parameters
    ----------
    loops : dict of str to LoopAnalysis
        Loop name → its analysis, whose ``step`` holds the response (s, m) and its
        ``step_info`` figures (Values).
    """
    fig, ax = new_subplots(figsize=(8, 3.6))
    for name, analysis in loops.items():
        step = analysis.step
        info = step["info"]
        ax.step(step["time"], step["position"], where="post", color=LOOP_COLOURS[name],
                label=f"{name}: rise {info['RiseTime'].text('.1f', ' s', False)}, settling "
                      f"{info['SettlingTime'].text('.1f', ' s', False)}, overshoot "
                      f"{info['Overshoot'].text('.1f', ' %', False)}")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xlim(0, 30)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.set_title("unit step of the reference position, u = −K (x − x_r), at the operating point")
    ax.legend(loc="lower right")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def spectral_radius_along_run(frozen, attitude_run: dict | None = None) -> bytes:
    """Spectral radius of both E-SSPC loops along the run, with its parameters below.

    Parameters
    ----------
    frozen : FrozenTimeResult
        :func:`quadcosim.analysis.esspc_loops.frozen_time_along_run`'s result (U1 in N,
        angles in rad, drawn in degrees).
    attitude_run : dict, optional
        :func:`quadcosim.analysis.attitude.attitude_along_run`'s result with ``hinf_z``
        already divided by γ; adds a third panel.
    """
    rows = 3 if attitude_run is not None else 2
    fig, axes = new_subplots(rows, 1, figsize=(8, 2.6 * rows + 0.6), sharex=True)
    for name in ("height", "xy"):
        worst = frozen.worst(name)
        axes[0].plot(frozen.time, frozen.radius[name], color=LOOP_COLOURS[name],
                     label=f"{name}: worst {worst['spectral_radius']:.4f} at "
                           f"t = {worst['time_s']:.1f} s")
    axes[0].set_ylabel("spectral radius of A − BK")
    axes[0].set_title("E-SSPC, frozen-time closed loop along the recorded run (< 1: stable)")
    axes[0].legend()
    axes[1].plot(frozen.time, frozen.U1, color="tab:orange", label="U1 (N), x–y parameter")
    axes[1].set_ylabel("U1 (N)")
    twin = axes[1].twinx()
    twin.plot(frozen.time, np.degrees(frozen.phi), color="tab:blue", lw=0.8, label="φ (deg)")
    twin.plot(frozen.time, np.degrees(frozen.theta), color="tab:cyan", lw=0.8, label="θ (deg)")
    twin.set_ylabel("φ, θ (deg), height parameters")
    twin.grid(False)
    lines = axes[1].get_legend_handles_labels()
    lines2 = twin.get_legend_handles_labels()
    axes[1].legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="upper right", ncol=3)
    if attitude_run is not None:
        ax = axes[2]
        ax.plot(attitude_run["time"], attitude_run["hinf_z"], color="black")
        ax.set_ylabel("‖T_zω‖∞ / γ")
        ax.set_title("attitude loop, frozen-time H∞ norm along the run (matched model)")
        ax.ticklabel_format(axis="y", useOffset=False)
    axes[-1].set_xlabel("time (s)")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def envelope(result, visited: dict | None = None) -> bytes:
    """Spectral radius of the height loop over tilt and of the x–y loop over thrust.

    Parameters
    ----------
    result : EnvelopeResult
        :func:`quadcosim.analysis.esspc_loops.envelope_grid`'s result (tilt in rad, drawn
        in degrees; thrust in N).
    visited : dict, optional
        ``tilt_deg_max`` (deg), ``U1_min`` and ``U1_max`` (N) of the recorded run, shaded.
    """
    fig, axes = new_subplots(1, 2, figsize=(9, 3.6))
    axes[0].plot(np.degrees(result.tilt), result.radius_height, color=LOOP_COLOURS["height"])
    axes[0].set_xlabel("tilt, arccos(cos φ cos θ) (deg)")
    axes[0].set_ylabel("spectral radius")
    axes[0].set_title("height loop over tilt")
    axes[1].plot(result.thrust, result.radius_xy, color=LOOP_COLOURS["xy"])
    axes[1].set_xlabel("thrust U1 (N)")
    axes[1].set_title("x–y loop over thrust")
    if visited:
        axes[0].axvspan(0, visited["tilt_deg_max"], color="grey", alpha=0.2,
                        label="visited by the run")
        axes[1].axvspan(visited["U1_min"], visited["U1_max"], color="grey", alpha=0.2,
                        label="visited by the run")
    for ax in axes:
        ax.axhline(1.0, color="tab:red", lw=0.8, ls="--", label="stability limit")
        ax.legend(loc="lower right" if ax is axes[1] else "center left")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def sample_time_sweep(sample_times, rates: dict, default_T: float, table: dict,
                      tracking_rmse: dict) -> bytes:
    """Decay rate −ln ρ / T of the dominant pole against T, with the paper-notes table, and
    the scenario's tracking RMSE re-run at several T (the criterion that picked T).

    Parameters
    ----------
    sample_times : array
        The swept sample times T (s).
    rates : dict of str to array
        Loop name → dominant rate ln ρ / T at each T (1/s, negative when decaying).
    default_T : float
        The scenario's sample time (s), marked.
    table : dict
        ``T`` (s) and per loop the decay rates (1/s) of the docs/paper-notes.md table.
    tracking_rmse : dict of float to float
        T (s) → 3-D position RMSE of the in-process run at that T (m).
    """
    fig, axes = new_subplots(2, 1, figsize=(8, 6.4), sharex=True,
                             gridspec_kw={"height_ratios": [1.6, 1]})
    ax = axes[0]
    for name, values in rates.items():
        ax.semilogx(sample_times, -values, color=LOOP_COLOURS[name],
                    label=f"{name}: dominant pole")
        ax.semilogx(table["T"], table[name], "o", mfc="none", color=LOOP_COLOURS[name],
                    label=f"{name}: docs/paper-notes.md table")
    ax.set_ylabel("decay rate −ln|z|/T (1/s)")
    ax.set_title("E-SSPC closed-loop speed against sample time (N2 = Nu = 3, hover)")
    ax.legend(loc="upper left")
    rmse = sorted(tracking_rmse.items())
    if rmse:
        axes[1].loglog(*zip(*rmse), "s-", color="black",
                       label="3-D RMSE over [10, 40] s, in-process run at each T")
        axes[1].axhline(0.05, color="tab:red", ls="--", lw=1,
                        label="paper's claim: RMSE ≤ 0.05 m")
        axes[1].set_ylabel("tracking RMSE (m)")
        axes[1].legend(loc="upper right")
    for a in axes:
        a.axvline(default_T, color="black", ls=":", lw=1.2,
                  label=f"default T = {default_T:g} s" if a is axes[0] else None)
    axes[0].legend(loc="upper left")
    axes[1].set_xlabel("E-SSPC sample time T (s)")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def attitude_poles(cases: list, analytic: np.ndarray) -> bytes:
    """s-plane poles of the attitude loop, nominal and ±20 % inertia, against the analytic roots.

    Parameters
    ----------
    cases : list of AttitudeCase
        The cases drawn (poles in 1/s); the colour follows the label.
    analytic : array of complex
        :func:`quadcosim.analysis.attitude.analytic_poles` of the nominal loop (1/s).
    """
    fig, axes = new_subplots(1, 2, figsize=(9, 3.8), gridspec_kw={"width_ratios": [1.4, 1]})
    for ax, (lo, hi) in zip(axes, ((-700, -150), (-12, 0))):
        mask = (analytic.real >= lo) & (analytic.real <= hi)
        ax.plot(analytic.real[mask], analytic.imag[mask], "o", ms=12, mfc="none",
                color="grey", label="analytic, nominal: (sI+X)(s²I+k_d sI+k_i I)")
        for case in cases:
            p = case.poles[(case.poles.real >= lo) & (case.poles.real <= hi)]
            ax.plot(p.real, p.imag, "x", ms=8, mew=1.6, color=CASE_COLOURS.get(case.label),
                    label=case.label)
        ax.set_xlim(lo, hi)
        ax.set_xlabel("Re s (1/s)")
        ax.set_ylabel("Im s (rad/s)")
    axes[0].set_ylim(-1, 1)
    axes[0].set_title("fast poles −eig(X), X = M⁻¹(C + I/ω_u²)")
    axes[1].set_ylim(-7, 7)
    axes[1].set_title("slow poles s² + k_d s + k_i (×3)")
    axes[0].legend(loc="upper left")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def attitude_sigma(systems: dict, gamma: float, angle_systems: dict,
                   systems_peaks: dict | None = None) -> bytes:
    """Largest singular value of ω → z (against γ, ``systems_peaks``: label -> H∞ norm) and
    of τ_d → e.

    Parameters
    ----------
    systems : dict of str to control.StateSpace
        Case label → ω → z (:func:`quadcosim.analysis.attitude.disturbance_to_z`).
    gamma : float
        Design attenuation level γ (dimensionless), drawn as a line.
    angle_systems : dict of str to control.StateSpace
        Case label → τ_d (N·m) → e (rad)
        (:func:`quadcosim.analysis.attitude.torque_to_angle_error`).
    systems_peaks : dict of str to Value, optional
        Case label → its ‖T_zω‖∞, written in the legend.
    """
    fig, axes = new_subplots(1, 2, figsize=(9, 3.8))
    w = np.geomspace(1e-2, 1e4, 500)
    for label, sys in systems.items():
        sigma = control.singular_values_response(sys, w).magnitude[0].ravel()
        peak = systems_peaks.get(label) if systems_peaks else None
        text = f"{label}: peak {peak.text('.4f', '', False)}" if peak is not None else label
        axes[0].semilogx(w, sigma, color=CASE_COLOURS.get(label), label=text)
    axes[0].axhline(gamma, color="tab:red", ls="--", lw=1, label=f"γ = {gamma:g}")
    axes[0].set_ylabel("σ_max(T_zω(jω))")
    axes[0].set_title("ω = ρ τ_d → z = W[x̂; u] (eq. 29–30)")
    axes[0].set_ylim(0, 1.2 * gamma)
    for label, sys in angle_systems.items():
        sigma = control.singular_values_response(sys, w).magnitude[0].ravel()
        axes[1].loglog(w, sigma, color=CASE_COLOURS.get(label), label=label)
    axes[1].set_ylabel("σ_max (rad per N·m)")
    axes[1].set_title("disturbance moment τ_d → angle error e")
    for ax in axes:
        ax.set_xlabel("frequency (rad/s)")
        ax.legend(loc="lower left" if ax is axes[0] else "lower center")
    return _png(fig)


@matplotlib.rc_context(STYLE)
def attitude_sampled(steps, radii: dict, largest: dict, run_step: float) -> bytes:
    """Spectral radius of the sampled attitude loop against the step, with the limits.

    Parameters
    ----------
    steps : array
        Sample steps h (s), drawn in ms.
    radii : dict of str to array
        Case label → spectral radius at each step.
    largest : dict of str to Value
        Case label → largest stable step (s).
    run_step : float
        The run's attitude step (s), marked.
    """
    fig, ax = new_subplots(figsize=(8, 3.8))
    for label, values in radii.items():
        colour = CASE_COLOURS.get(label)
        limit = largest[label].scaled(1e3)
        ax.plot(np.asarray(steps) * 1e3, values, color=colour, label=f"{label}: largest "
                f"stable step {limit.text('.3f', ' ms', False)}")
        if limit.defined:
            ax.axvline(limit.number, color=colour, ls=":", lw=1)
    ax.axhline(1.0, color="tab:red", ls="--", lw=1, label="stability limit")
    ax.axvline(run_step * 1e3, color="tab:blue", lw=1.5, label=f"run step {run_step * 1e3:g} ms")
    ax.set_xlabel("attitude-loop step h (ms), ZOH torques, exact plant discretisation")
    ax.set_ylabel("spectral radius")
    ax.set_ylim(0.9, 1.5)
    ax.set_title("sampled attitude loop at rest")
    ax.legend(loc="upper left")
    return _png(fig)
