"""Linear analysis of the tracking loops as they are closed (paper and enhanced modes).

:mod:`quadcosim.analysis.esspc_loops` analyses the E-SSPC's own design model (eqs. 22–23,
Euler-discretised double integrators driven directly by the virtual input). The loop the
E-SSPC closes around the vehicle differs in two ways that decide how well a path is tracked:

* the virtual input reaches the vehicle through the H∞ controller's reference filter
  F(s) = ω_f²/(s² + 2ζ_f ω_f s + ω_f²) (the attitude then follows η_d exactly: matched model,
  η̈_d fed forward, so the H∞ error stays zero);
* the plant is a double integrator sampled with a zero-order hold (position moves by
  v T + a T²/2 over a sample, not v T).

Models (per horizontal axis, linearised at hover U1 = m g, ψ = 0; the axes decouple):

    ṗ = v,  v̇ = (U1/m) f + d,  f̈ = ω_f² (u − f) − 2ζ_f ω_f ḟ,     measured y = (p, v, f)
    height: ż = w, ẇ = ΔU1/m + d,                                 measured y = (z, w)

with u the held virtual input, ΔU1 the held thrust change, d an acceleration disturbance
(force/m: wind, mass error), all sampled exactly (ZOH) at the E-SSPC's T. The controller is
the E-SSPC's unconstrained law u = −K (p, v) (:func:`esspc_loops.receding_horizon_gain`),
plus, with the disturbance observer (:class:`quadcosim.models.esspc.DisturbanceObserver`),
u = −K (p, v) − d̂/(U1/m) with

    d̂_k = (1 − α) d̂_{k−1} + α ((v_k − v_{k−1})/T − (U1/m)(f_{k−1} + f_k)/2),  α = 1 − e^{−T/τ}

(height: d̂_k = (1 − α) d̂_{k−1} + α ((w_k − w_{k−1})/T − ΔU1_{k−1}/m), ΔU1 = −K (z, w) − m d̂).

Numbers: closed-loop poles (z, and ln z / T), loop broken at the plant input
L(z) = −C(z) P(z): phase margin (:func:`phase_margin`), gain-margin interval
(spectral-radius scan, :func:`esspc_loops.stable_gain_interval`), sensitivity peak
Ms = ‖1/(1 + L)‖∞ (slycot); the steady-state error for a constant disturbance; the peak
position deviation after the velocity kick g ω_u² τ_d / k_i that a moment step τ_d gives
(the H∞ integral settles at ∫(η − η_d) = −ω_u² τ_d/k_i); and the *feed-forward error*
E(ω) = 1 − F(jω) sinc²(ωT/2) e^{jωd}, the fraction of a path acceleration at ω that the
held, lead-compensated feed-forward does not deliver (the mean over [t + d, t + T + d] held
over [t, t + T) has the fundamental sinc²(ωT/2) e^{jωd}).

:func:`analyse` returns all of it as JSON-ready data for a closed-loop configuration,
:func:`report_sections` renders it in the section format of :mod:`quadcosim.analysis.report`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from quadcosim.models.closed_loop import ClosedLoopConfig
from quadcosim.models.discretise import expm
from quadcosim.models.parameters import ESSPCParameters, HinfParameters

from . import esspc_loops as es
from .criteria import (
    MAX_SENSITIVITY_PEAK,
    MIN_GAIN_MARGIN_DB,
    MIN_PHASE_MARGIN_DEG,
    MIN_TIME_SCALE_SEPARATION,
    verdict,
)
from .margins import (
    Value,
    gain_margin_values,
    instability,
    phase_margin,
    phase_margin_values,
    undefined_margins,
)

#: Sub-steps per sample at which the kick response is evaluated between samples.
SUBSTEPS = 20


@dataclass
class SampledLoop:
    """One loop as closed: discrete plant (inputs u, d), controller u = C(z) y.

    Attributes
    ----------
    name : str
        "xy" (one horizontal axis) or "height".
    T : float
        Sample time (s).
    A_c, B_u, B_d, C : arrays
        Continuous plant ẋ = A_c x + B_u u + B_d d, measured y = C x.
    controller : control.StateSpace
        Discrete (dt = T) controller from y to u.
    """

    name: str
    T: float
    A_c: np.ndarray
    B_u: np.ndarray
    B_d: np.ndarray
    C: np.ndarray
    controller: control.StateSpace

    def discrete_plant(self, h: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Φ, Γ_u, Γ_d) of the exact ZOH discretisation over h (default T)."""
        h = self.T if h is None else h
        n = self.A_c.shape[0]
        M = np.zeros((n + 2, n + 2))
        M[:n, :n], M[:n, n:n + 1], M[:n, n + 1:] = self.A_c, self.B_u, self.B_d
        E = expm(M * h)
        return E[:n, :n], E[:n, n:n + 1], E[:n, n + 1:]

    def closed_matrices(self, gain: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(A_cl, B_cl) of [x; c](k+1) = A_cl [x; c](k) + B_cl d(k), a gain in the u path."""
        Phi, Gu, Gd = self.discrete_plant()
        K = self.controller
        Dc = np.asarray(K.D, dtype=float)
        nc = K.nstates
        A = Phi + gain * Gu @ Dc @ self.C
        if nc:
            Ac, Bc, Cc = (np.asarray(M, dtype=float) for M in (K.A, K.B, K.C))
            A = np.block([[A, gain * Gu @ Cc], [Bc @ self.C, Ac]])
        return A, np.vstack([Gd, np.zeros((nc, 1))])

    def loop_transfer(self) -> control.StateSpace:
        """L(z) = −C(z) P_u(z), the loop broken at the plant input (negative feedback)."""
        Phi, Gu, _ = self.discrete_plant()
        plant = control.ss(Phi, Gu, self.C, np.zeros((self.C.shape[0], 1)), dt=self.T)
        return -control.series(plant, self.controller)


def _observer_gain(params: ESSPCParameters) -> float:
    """α = 1 − e^{−T/τ} of the disturbance observer (0 when it is off)."""
    if not params.disturbance_observer:
        return 0.0
    return 1.0 - math.exp(-params.sample_time / params.observer_time_constant)


def xy_loop(esspc: ESSPCParameters, hinf: HinfParameters, U1: float | None = None) -> SampledLoop:
    """One horizontal axis as closed.

    Parameters
    ----------
    esspc : ESSPCParameters
        Sample time, horizons, weights, nominal mass, lead and observer.
    hinf : HinfParameters
        Its reference filter (ω_f, ζ_f), through which the attitude reference acts.
    U1 : float, optional
        Thrust of the operating point (N); default the nominal hover m g.
    """
    U1 = esspc.m * esspc.g if U1 is None else U1
    b = U1 / esspc.m
    w, z = hinf.ref_filter_omega, hinf.ref_filter_zeta
    A_c = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, b, 0.0], [0.0, 0.0, 0.0, 1.0],
                    [0.0, 0.0, -w * w, -2.0 * z * w]])
    B_u = np.array([[0.0], [0.0], [0.0], [w * w]])
    B_d = np.array([[0.0], [1.0], [0.0], [0.0]])
    C = np.eye(4)[:3]
    design = es.error_model("xy", esspc, es.OperatingPoint(U1))
    K = es.receding_horizon_gain(design, "xy", esspc)[0, :2]
    T, alpha = esspc.sample_time, _observer_gain(esspc)
    if alpha == 0.0:
        controller = control.ss([], [], [], [[-K[0], -K[1], 0.0]], dt=T)
    else:
        a_c = np.array([1.0 - alpha, -alpha / T, -alpha * b / 2.0])
        a_y = np.array([0.0, alpha / T, -alpha * b / 2.0])
        Ac = np.vstack([a_c, np.zeros(3), np.zeros(3)])
        Bc = np.vstack([a_y, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        controller = control.ss(Ac, Bc, [-a_c / b], [np.array([-K[0], -K[1], 0.0]) - a_y / b],
                                dt=T)
    return SampledLoop("xy", T, A_c, B_u, B_d, C, controller)


def height_loop(esspc: ESSPCParameters) -> SampledLoop:
    """The height loop as closed, level (cos φ cos θ = 1).

    Parameters
    ----------
    esspc : ESSPCParameters
        Sample time, horizons, weights, nominal mass and observer.
    """
    m, T = esspc.m, esspc.sample_time
    A_c = np.array([[0.0, 1.0], [0.0, 0.0]])
    B_u, B_d, C = np.array([[0.0], [1.0 / m]]), np.array([[0.0], [1.0]]), np.eye(2)
    design = es.error_model("height", esspc, es.OperatingPoint(m * esspc.g))
    K = es.receding_horizon_gain(design, "height", esspc)[0]
    alpha = _observer_gain(esspc)
    if alpha == 0.0:
        controller = control.ss([], [], [], [[-K[0], -K[1]]], dt=T)
    else:
        a_c = np.array([1.0 - alpha, -alpha / T, -alpha / m])
        a_y = np.array([0.0, alpha / T])
        Cc, Dc = -m * a_c, -K - m * a_y
        controller = control.ss(np.vstack([a_c, np.zeros(3), Cc]),
                                np.vstack([a_y, [0.0, 1.0], Dc]), [Cc], [Dc], dt=T)
    return SampledLoop("height", T, A_c, B_u, B_d, C, controller)


def feedforward_error(omega, sample_time: float, lead: float,
                      hinf: HinfParameters) -> np.ndarray:
    """E(ω) = 1 − F(jω) sinc²(ωT/2) e^{jωd}: the share of the path's acceleration the
    feed-forward misses (complex, dimensionless).

    Parameters
    ----------
    omega : float or array
        Path frequency ω (rad/s).
    sample_time : float
        E-SSPC sample time T (s).
    lead : float
        Feed-forward lead d (s).
    hinf : HinfParameters
        Its reference filter F.
    """
    omega = np.asarray(omega, dtype=float)
    w, z = hinf.ref_filter_omega, hinf.ref_filter_zeta
    s = 1j * omega
    F = w * w / (s * s + 2.0 * z * w * s + w * w)
    x = omega * sample_time / 2.0
    sinc = np.where(x == 0.0, 1.0, np.sin(x) / np.where(x == 0.0, 1.0, x))
    return 1.0 - F * sinc**2 * np.exp(1j * omega * lead)


def feedforward_tracking_error(esspc: ESSPCParameters, hinf: HinfParameters, omega: float,
                               acceleration: float) -> float:
    """Predicted amplitude (m) of the position error along a horizontal axis whose path is a
    sinusoid.

    Parameters
    ----------
    esspc, hinf : ESSPCParameters, HinfParameters
        The loop (see :func:`xy_loop`).
    omega : float
        Path frequency ω (rad/s).
    acceleration : float
        The path's acceleration amplitude a (m/s²).

    Notes
    -----
    The feed-forward misses E(ω) a; that acts like an acceleration disturbance at the plant
    input, which the loop passes with its input sensitivity S(e^{jωT}) = 1/(1 + L): the
    error is |E(ω)| a/ω² |S| (double integrator, slow compared with the filter).
    """
    loop = xy_loop(esspc, hinf)
    L = complex(loop.loop_transfer()(np.exp(1j * omega * esspc.sample_time)))
    E = feedforward_error(omega, esspc.sample_time, esspc.feedforward_lead, hinf)
    return float(abs(E) * acceleration / omega**2 / abs(1.0 + L))


def moment_step_kick(hinf: HinfParameters, g: float, moment: float = 1.0) -> float:
    """Velocity change (m/s) a persistent moment step leaves: g ω_u² τ_d / k_i.

    Parameters
    ----------
    hinf : HinfParameters
        ω_u and k_i.
    g : float
        Gravity (m/s²).
    moment : float
        The moment step τ_d (N·m).
    """
    return g * hinf.wu**2 * moment / hinf.ki


def kick_response(loop: SampledLoop, kick: float, duration: float = 15.0) -> np.ndarray:
    """Position (m) after a velocity kick at a sample instant, every T/SUBSTEPS.

    Parameters
    ----------
    loop : SampledLoop
    kick : float
        The velocity change (m/s).
    duration : float
        Length of the response (s).
    """
    A_cl, _ = loop.closed_matrices()
    n_plant = loop.A_c.shape[0]
    Phi_h, Gu_h, _ = loop.discrete_plant(loop.T / SUBSTEPS)
    K = loop.controller
    X = np.zeros(A_cl.shape[0])
    X[1] = kick
    if K.nstates:  # the observer saw the kick build up through the measured tilt: δ = 0
        X[n_plant + 1] = kick
    out = []
    for _ in range(int(round(duration / loop.T))):
        x, c = X[:n_plant].copy(), X[n_plant:]
        u = np.asarray(K.D, dtype=float) @ (loop.C @ x)
        if K.nstates:
            u = u + np.asarray(K.C, dtype=float) @ c
        for _ in range(SUBSTEPS):
            out.append(x[0])
            x = Phi_h @ x + (Gu_h @ np.atleast_1d(u)).ravel()
        X = A_cl @ X
    return np.array(out)


def loop_numbers(loop: SampledLoop, kick: float) -> dict:
    """Poles, margins, disturbance figures of one loop (see module docstring).

    The margins, the sensitivity peak, the steady-state error and the kick figures are
    :class:`~quadcosim.analysis.margins.Value`s: undefined (with the reason) for a loop not
    asymptotically stable, the kick figures also for the height loop (computed for the x–y
    loop only).

    Parameters
    ----------
    loop : SampledLoop
    kick : float
        The velocity kick (m/s) of the disturbance figures.
    """
    A_cl, B_cl = loop.closed_matrices()
    poles = np.linalg.eigvals(A_cl)
    rho = float(np.max(np.abs(poles)))
    unstable = instability(rho)
    L = loop.loop_transfer()
    if unstable is None:
        pm, w_pc = phase_margin_values(L)
        _, gm_db, gm_lower = gain_margin_values(*es.stable_gain_interval(
            lambda k: es.spectral_radius(loop.closed_matrices(k)[0])))
        one = control.ss([], [], [], [[1.0]], dt=loop.T)
        Ms = Value.of(control.norm(control.feedback(one, L), p="inf", method="slycot"),
                      "a closed-loop pole on the unit circle")
        steady = Value(float(np.linalg.solve(np.eye(A_cl.shape[0]) - A_cl, B_cl)[0, 0]))
    else:
        none = undefined_margins(unstable)
        pm, w_pc, gm_db, gm_lower = (none["phase_margin_deg"], none["gain_crossover_rad_s"],
                                     none["gain_margin_upper_db"], none["gain_margin_lower"])
        Ms, steady = Value.unbounded(unstable), Value.none(unstable)
    nonzero = poles[np.abs(poles) > 1e-12]
    rates = np.log(nonzero.astype(complex)) / loop.T
    if loop.name != "xy":
        kick_peak = kick_rms = Value.none("computed for the x–y loop only")
    elif unstable is not None:
        kick_peak = kick_rms = Value.none(unstable)
    else:
        response = kick_response(loop, kick)
        kick_peak = Value(float(np.max(np.abs(response))))
        kick_rms = Value(float(np.sqrt(np.mean(response**2))))
    return {
        "sample_time_s": loop.T,
        "poles": [{"re": float(p.real), "im": float(p.imag), "abs": float(abs(p))}
                  for p in sorted(poles, key=lambda p: -abs(p))],
        "spectral_radius": rho,
        "instability": unstable,
        "dominant_rate_per_s": (Value(math.log(rho) / loop.T) if rho > 0
                                else Value.none("every pole at z = 0, ln ρ = −∞")),
        "natural_frequencies_rad_s": sorted(float(abs(r)) for r in rates),
        "gain_margin_db": gm_db,
        "gain_margin_lower": gm_lower,
        "phase_margin_deg": pm,
        "crossover_rad_s": w_pc,
        "sensitivity_peak": Ms,
        "steady_error_per_unit_disturbance_m": steady,
        "kick_m_per_s": kick,
        "kick_peak_m": kick_peak,
        "kick_rms_15s_m": kick_rms,
    }


def analyse(config: ClosedLoopConfig, path_frequencies=(0.5, 0.6, 1.0, 1.2)) -> dict:
    """The sampled loops of ``config`` (its E-SSPC and H∞ parameters) as JSON-ready data.

    Parameters
    ----------
    config : ClosedLoopConfig
        The run whose loops are analysed (paper or enhanced).
    path_frequencies : sequence of float
        Path frequencies (rad/s) at which the feed-forward error is tabulated.

    Returns
    -------
    dict
        ``mode`` ("enhanced" or "paper"), ``esspc`` (the relevant parameters), ``loops``
        (``xy``, ``height``: :func:`loop_numbers`), ``feedforward`` (|E(ω)| and its phase),
        ``design_model`` (ω_n of the E-SSPC's own x–y model, for the cascade rule),
        ``verdicts`` (the report's format); JSON-ready once
        :func:`quadcosim.analysis.margins.json_ready` writes its Values.
    """
    esspc, hinf = config.esspc, config.hinf
    kick = moment_step_kick(hinf, esspc.g)
    loops = {"xy": loop_numbers(xy_loop(esspc, hinf), kick),
             "height": loop_numbers(height_loop(esspc), kick)}
    E = feedforward_error(np.asarray(path_frequencies), esspc.sample_time,
                          esspc.feedforward_lead, hinf)
    design = es.analyse_loop("xy", esspc, es.hover_point(esspc))
    xy_wn = design.fastest_natural_frequency
    attitude_slowest = _slowest_attitude_frequency(hinf)
    enhanced = bool(esspc.feedforward_lead or esspc.disturbance_observer)
    data = {
        "mode": "enhanced" if enhanced else "paper",
        "esspc": {"sample_time_s": esspc.sample_time, "N2_xy": esspc.N2_xy, "Nu_xy": esspc.Nu_xy,
                  "N2_z": esspc.N2_z, "Nu_z": esspc.Nu_z,
                  "feedforward_lead_s": esspc.feedforward_lead,
                  "disturbance_observer": esspc.disturbance_observer,
                  "observer_time_constant_s": esspc.observer_time_constant,
                  "reference_filter_delay_s": hinf.reference_delay},
        "loops": loops,
        "feedforward": {"omega_rad_s": [float(w) for w in path_frequencies],
                        "error_magnitude": [float(abs(e)) for e in E],
                        "error_phase_deg": [float(np.degrees(np.angle(e))) for e in E]},
        "design_model": {"xy_natural_frequency_rad_s": xy_wn,
                         "attitude_slowest_natural_frequency_rad_s": attitude_slowest,
                         "separation": separation(attitude_slowest, xy_wn)},
    }
    data["verdicts"] = verdicts(data)
    return data


def separation(attitude: float, xy: Value) -> Value:
    """Time-scale separation of the cascade: the attitude loop's slowest natural frequency
    over the x–y loop's (dimensionless).

    Parameters
    ----------
    attitude : float
        Slowest natural frequency of the attitude loop (rad/s).
    xy : Value
        Natural frequency of the x–y loop (rad/s), undefined if it has none.
    """
    if not xy.defined:
        return Value.none(f"the x–y loop has no natural frequency: {xy.reason}")
    return Value(attitude / xy.number)


def _slowest_attitude_frequency(hinf: HinfParameters) -> float:
    from . import attitude as att

    return float(min(abs(p) for p in att.analytic_poles(hinf)))


def verdicts(data: dict) -> list[dict]:
    """PASS/FAIL per loop as closed (stable; GM, PM, Ms as in the report) and the cascade.

    Parameters
    ----------
    data : dict
        What :func:`analyse` returns.
    """
    out = []
    mode = data["mode"]
    for name, label in (("xy", "x–y"), ("height", "height")):
        n = data["loops"][name]
        gm, pm, Ms = n["gain_margin_db"], n["phase_margin_deg"], n["sensitivity_peak"]
        unstable = n["instability"]
        passed = (unstable is None and gm.at_least(MIN_GAIN_MARGIN_DB)
                  and pm.at_least(MIN_PHASE_MARGIN_DEG) and Ms.at_most(MAX_SENSITIVITY_PEAK))
        detail = unstable is None  # an unstable loop's reason is given once, at the end
        out.append(verdict(
            f"{mode} {label} loop as closed (ZOH plant, reference filter"
            f"{', observer' if data['esspc']['disturbance_observer'] else ''})", passed,
            f"ρ < 1; GM ≥ {MIN_GAIN_MARGIN_DB:g} dB, PM ≥ {MIN_PHASE_MARGIN_DEG:g}°, "
            f"Ms ≤ {MAX_SENSITIVITY_PEAK:g}",
            f"ρ = {n['spectral_radius']:.4f} "
            f"(rate {n['dominant_rate_per_s'].text('.3f', ' 1/s', detail)}), "
            f"GM {gm.text('.1f', ' dB', detail)}, PM {pm.text('.1f', '°', detail)}, "
            f"Ms {Ms.text('.2f', '', detail)}" + ("" if detail else f": {unstable}")))
    d = data["design_model"]
    out.append(verdict(
        f"{mode} cascade", d["separation"].at_least(MIN_TIME_SCALE_SEPARATION),
        f"slowest attitude natural frequency ≥ {MIN_TIME_SCALE_SEPARATION:g} × the x–y "
        "design loop's",
        f"{d['attitude_slowest_natural_frequency_rad_s']:.2f} rad/s vs "
        f"{d['xy_natural_frequency_rad_s'].text('.3f', ' rad/s')} "
        f"(× {d['separation'].text('.1f')})"))
    return out


def report_sections(data: dict) -> list[tuple[str, object]]:
    """The analysis as report sections: ("h2"|"p"|"table", payload), see analysis/report.py.

    Parameters
    ----------
    data : dict
        What :func:`analyse` returns.
    """
    e = data["esspc"]
    observer = (f"on, τ = {e['observer_time_constant_s']:g} s" if e["disturbance_observer"]
                else "off")
    out = [("h2", f"Tracking loops as closed ({data['mode']} mode)"),
           ("p", f"T = {e['sample_time_s']:g} s, horizons N2 = Nu = {e['N2_xy']} (x–y), "
                 f"{e['N2_z']} (height); feed-forward lead {e['feedforward_lead_s']:g} s "
                 f"(reference-filter delay {e['reference_filter_delay_s']:g} s); disturbance "
                 f"observer {observer}. Plant sampled exactly (ZOH), the attitude reference "
                 "through the H∞ reference filter; definitions in docs/tracking.md.")]
    rows = []
    for name, n in data["loops"].items():
        rows.append([name, f"{n['spectral_radius']:.4f}", n["dominant_rate_per_s"].text(".3f"),
                     n["gain_margin_db"].text(".1f"), n["phase_margin_deg"].text(".1f"),
                     n["crossover_rad_s"].text(".2f"), n["sensitivity_peak"].text(".2f"),
                     n["steady_error_per_unit_disturbance_m"].text(".4f"),
                     n["kick_peak_m"].text(".4f")])
    out.append(("table", (["loop", "ρ", "ln ρ/T (1/s)", "GM (dB)", "PM (°)", "ω_c (rad/s)",
                           "Ms", "offset per 1 m/s² (m)", "peak after a 1 N·m step (m)"],
                          rows)))
    ff = data["feedforward"]
    out.append(("table", (["path ω (rad/s)"] + [f"{w:g}" for w in ff["omega_rad_s"]],
                          [["|E(ω)| undelivered feed-forward"]
                           + [f"{m:.4f}" for m in ff["error_magnitude"]]])))
    return out


__all__ = ["SampledLoop", "analyse", "feedforward_error", "feedforward_tracking_error",
           "height_loop", "kick_response", "phase_margin",
           "loop_numbers", "moment_step_kick", "report_sections", "separation", "verdicts",
           "xy_loop"]
