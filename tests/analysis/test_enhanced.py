"""The loops as closed (analysis/enhanced.py) against independent computations: the nonlinear
in-process loop, a time-domain simulation of the held, lead-compensated, filtered
feed-forward, frequency sweeps, closed-form steady states."""

import dataclasses
import json
import math

import control
import numpy as np
import pytest
from scipy.linalg import expm

from quadcosim.analysis import enhanced as en
from quadcosim.analysis.margins import json_ready
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.metrics import reference_positions
from quadcosim.models.parameters import (
    DisturbanceStep,
    ESSPCParameters,
    HinfParameters,
    InitialState,
    enhanced_esspc_parameters,
)
from quadcosim.models.trajectories import FigureEight, Hover

PAPER, ENHANCED, HINF = ESSPCParameters(), enhanced_esspc_parameters(), HinfParameters()
NO_OBSERVER = dataclasses.replace(ENHANCED, disturbance_observer=False)


@pytest.mark.parametrize("esspc", [PAPER, NO_OBSERVER, ENHANCED], ids=["paper", "lead+N14",
                                                                       "enhanced"])
def test_force_step_response_equals_the_nonlinear_loop(esspc):
    """0.1 N steps along x and z at hover, sampled at the MPC instants: the linear loops as
    closed against the full in-process loop (H∞ attitude loop, nonlinear rigid body). The
    x–y model neglects the attitude loop's own error dynamics (a few per cent), the height
    model nothing but the tilt."""
    force, m = 0.1, 0.74
    config = ClosedLoopConfig(esspc=esspc, trajectory=Hover(0, 0, 1.0, 0.0), stop_time=12.0,
                              initial_state=InitialState(z=1.0, psi=0.0),
                              disturbances=(DisturbanceStep(1.0, "dist_fx", force),
                                            DisturbanceStep(1.0, "dist_fz", force)))
    run = simulate(config)
    T = esspc.sample_time
    rows = [round((1.0 + k * T) / 1e-3) for k in range(int(10 / T))]
    for loop, column, offset, tolerance in ((en.xy_loop(esspc, HINF), "plant.x", 0.0, 0.04),
                                            (en.height_loop(esspc), "plant.z", 1.0, 0.005)):
        A, B = loop.closed_matrices()
        X, linear = np.zeros(A.shape[0]), []
        for _ in rows:
            linear.append(X[0])
            X = A @ X + B[:, 0] * force / m
        measured = run[column][rows] - offset
        assert np.abs(np.array(linear) - measured).max() <= tolerance * np.abs(measured).max()


@pytest.mark.parametrize("T,lead", [(0.2, 0.0), (0.2, 0.1), (0.1, 0.1), (0.1, 0.03)])
def test_feedforward_error_equals_a_time_domain_simulation(T, lead):
    """a(t) = sin ωt; the E-SSPC's feed-forward: the mean of a over [kT + d, kT + T + d]
    held over [kT, kT + T), through the reference filter (exact at 1 ms); the fundamental
    of the delivered acceleration, fitted by least squares, is (1 − E(ω)) e^{jωt}."""
    omega, h = 1.2, 1e-3
    w, z = HINF.ref_filter_omega, HINF.ref_filter_zeta
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * z * w, w * w], [0.0, 0.0, 0.0]])
    E = expm(A * h)
    x = np.zeros(2)
    n_per = round(T / h)
    out, times = [], []
    for k in range(int(60 / T)):
        t0 = k * T
        u = (math.cos(omega * (t0 + lead)) - math.cos(omega * (t0 + T + lead))) / (omega * T)
        for j in range(n_per):
            times.append(t0 + j * h)
            out.append(x[0])
            x = E[:2, :2] @ x + E[:2, 2] * u
    t, y = np.array(times), np.array(out)
    keep = t > 10.0  # the filter's start-up gone
    basis = np.stack([np.sin(omega * t[keep]), np.cos(omega * t[keep])], axis=1)
    c = np.linalg.lstsq(basis, y[keep], rcond=None)[0]
    delivered = c[0] + 1j * c[1]      # y ≈ Im(delivered · e^{jωt})
    assert 1.0 - delivered == pytest.approx(en.feedforward_error(omega, T, lead, HINF),
                                            abs=2e-4)


def test_predicted_figure_eight_error_equals_the_paper_loop():
    """Issue 13's figure-eight in paper mode without the moment steps: the amplitudes of the
    x error (at 0.6 rad/s) and the y error (at 1.2 rad/s) against |E| a/ω² |S|."""
    path = FigureEight(1.5, 0.6, 1.5, 0.0)
    run = simulate(ClosedLoopConfig(trajectory=path, disturbances=()))
    keep = run.time >= 10.0
    t = run.time[keep]
    error = np.stack([run[f"plant.{a}"][keep] for a in "xy"], axis=1) - \
        reference_positions(path, t)[:, :2]
    # measured: within 0.4 % (y) and 3.1 % (x) of the prediction, which neglects the coupling
    # of the axes through the thrust and the attitude loop
    for axis, omega, acceleration, rel in ((0, 0.6, 1.5 * 0.36, 0.04),
                                           (1, 1.2, 0.75 * 1.44, 0.01)):
        basis = np.stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)], axis=1)
        c = np.linalg.lstsq(basis, error[:, axis], rcond=None)[0]
        predicted = en.feedforward_tracking_error(PAPER, HINF, omega, acceleration)
        assert math.hypot(c[0], c[1]) == pytest.approx(predicted, rel=rel)


def test_kick_response_predicts_the_peak_after_a_moment_step():
    """The velocity kick g ω_u² τ_d/k_i as an impulse at a sample instant predicts the peak
    y deviation after a 1 N·m roll step at hover; the kick really builds up over ~0.3 s, so
    the impulse underestimates the peak by a few per cent."""
    for esspc in (PAPER, ENHANCED):
        run = simulate(ClosedLoopConfig(esspc=esspc, trajectory=Hover(0, 0, 1.0, 0.0),
                                        initial_state=InitialState(z=1.0, psi=0.0),
                                        disturbances=(DisturbanceStep(1.0, "dist_tau_phi",
                                                                      1.0),), stop_time=16.0))
        kick = en.moment_step_kick(HINF, esspc.g)
        predicted = en.loop_numbers(en.xy_loop(esspc, HINF), kick)["kick_peak_m"].number
        measured = np.abs(run["plant.y"]).max()
        assert predicted < measured < 1.10 * predicted


def test_steady_offset_without_observer_is_d_over_g_K0_and_zero_with_it():
    loop = en.xy_loop(PAPER, HINF)
    K0 = -float(np.asarray(loop.controller.D)[0, 0])
    numbers = en.loop_numbers(loop, 0.0)
    assert numbers["steady_error_per_unit_disturbance_m"].number == pytest.approx(
        1.0 / (9.81 * K0), rel=1e-9)
    height = en.height_loop(PAPER)
    Kz0 = -float(np.asarray(height.controller.D)[0, 0])
    assert en.loop_numbers(height, 0.0)["steady_error_per_unit_disturbance_m"].number == \
        pytest.approx(0.74 / Kz0, rel=1e-9)
    for loop in (en.xy_loop(ENHANCED, HINF), en.height_loop(ENHANCED)):
        assert abs(en.loop_numbers(loop, 0.0)["steady_error_per_unit_disturbance_m"].number) \
            < 1e-12


@pytest.mark.parametrize("esspc", [PAPER, ENHANCED], ids=["paper", "enhanced"])
def test_margins_agree_with_a_frequency_sweep_and_the_gain_scan(esspc):
    for loop in (en.xy_loop(esspc, HINF), en.height_loop(esspc)):
        numbers = en.loop_numbers(loop, 0.0)
        L = loop.loop_transfer()
        w = np.geomspace(1e-3, math.pi / loop.T, 6000)
        Lw = np.array([complex(L(np.exp(1j * x * loop.T))) for x in w])
        assert numbers["sensitivity_peak"].number == pytest.approx(
            np.max(1 / np.abs(1 + Lw)), rel=2e-3)
        # at the gain-margin edge the closed loop is on the unit circle
        k = 10 ** (numbers["gain_margin_db"].number / 20)
        A_edge = loop.closed_matrices(k)[0]
        assert np.max(np.abs(np.linalg.eigvals(A_edge))) == pytest.approx(1.0, abs=1e-6)
        # the phase margin: the smallest angle between L and −1 over the crossovers |L| = 1
        crossings = np.nonzero(np.diff(np.sign(np.abs(Lw) - 1.0)))[0]
        angles = [math.degrees(abs(np.angle(-Lw[i]))) for i in crossings]
        assert numbers["phase_margin_deg"].number == pytest.approx(min(angles), abs=0.05)
        response = control.frequency_response(L, [numbers["crossover_rad_s"].number]).complex
        assert abs(response[0]) == pytest.approx(1.0, abs=1e-9)
        assert math.degrees(abs(np.angle(-response[0]))) == \
            pytest.approx(numbers["phase_margin_deg"].number, abs=1e-9)


def test_verdicts_pass_for_paper_and_enhanced_and_catch_a_fast_observer():
    for esspc in (PAPER, ENHANCED):
        data = en.analyse(ClosedLoopConfig(esspc=esspc))
        json.dumps(json_ready(data), allow_nan=False)  # JSON-ready for report.json
        assert [v["verdict"] for v in data["verdicts"]] == ["PASS"] * 3, data["verdicts"]
        assert data["mode"] == ("paper" if esspc == PAPER else "enhanced")
    fast = dataclasses.replace(ENHANCED, observer_time_constant=0.1)
    data = en.analyse(ClosedLoopConfig(esspc=fast))
    height = data["loops"]["height"]
    assert height["sensitivity_peak"].number > 2.0
    assert [v["verdict"] for v in data["verdicts"]] == ["PASS", "FAIL", "PASS"]


def test_report_sections_carry_the_numbers():
    data = en.analyse(ClosedLoopConfig(esspc=ENHANCED))
    sections = en.report_sections(data)
    assert [kind for kind, _ in sections] == ["h2", "p", "table", "table"]
    header, rows = sections[2][1]
    assert header[0] == "loop" and [r[0] for r in rows] == ["xy", "height"]
    assert rows[0][1] == f"{data['loops']['xy']['spectral_radius']:.4f}"
    assert sections[3][1][1][0][1:] == [f"{m:.4f}" for m in
                                        data["feedforward"]["error_magnitude"]]
