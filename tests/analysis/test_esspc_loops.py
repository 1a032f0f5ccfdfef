"""E-SSPC error loops against independent computations (brute-force minimiser, frequency sweeps,
hand-built matrices) and against the table in docs/paper-notes.md."""

import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from quadcosim.analysis import esspc_loops as es
from quadcosim.analysis.report import PAPER_NOTES_TABLE
from quadcosim.models.parameters import ESSPCParameters

PAPER = ESSPCParameters()
HOVER = es.hover_point(PAPER)
POINTS = [HOVER, es.OperatingPoint(U1=4.0, phi=0.4, theta=-0.3), es.OperatingPoint(U1=12.0)]


def assert_same_roots(actual, expected, rtol=1e-9, atol=1e-12):
    distance = np.abs(np.asarray(actual)[:, None] - np.asarray(expected)[None, :])
    rows, cols = linear_sum_assignment(distance)
    np.testing.assert_allclose(np.asarray(actual)[rows], np.asarray(expected)[cols],
                               rtol=rtol, atol=atol)


def hand_models(loop, point, T):
    """Eq. 22 (corrected) and eq. 23 written out by hand."""
    m = PAPER.m
    if loop == "height":
        A = np.array([[1, T], [0, 1.0]])
        B = np.array([[0], [T / m * math.cos(point.phi) * math.cos(point.theta)]])
        q, r, N2, Nu = np.array(PAPER.Qz), np.array([PAPER.Rz]), PAPER.N2_z, PAPER.Nu_z
    else:
        A = np.kron(np.eye(2), np.array([[1, T], [0, 1.0]]))
        B = np.kron(np.eye(2), np.array([[0], [T * point.U1 / m]]))
        q, r, N2, Nu = np.array(PAPER.Qxy), np.array(PAPER.Rxy), PAPER.N2_xy, PAPER.Nu_xy
    return A, B, q, r, N2, Nu


def brute_force_first_move(A, B, q, r, N2, Nu, x0):
    """Minimise Σ x(k+j)ᵀ diag(q) x(k+j) + Σ u(k+i)ᵀ diag(r) u(k+i) as a least-squares problem
    built by simulating each unit input sequence (no prediction matrices)."""
    n, p = B.shape

    def trajectory(x, moves):
        states = []
        for j in range(N2):
            u = moves[min(j, Nu - 1)]
            x = A @ x + B @ u
            states.append(x)
        return np.concatenate(states)

    free = trajectory(x0, np.zeros((Nu, p)))
    columns = []
    for index in range(Nu * p):
        moves = np.zeros(Nu * p)
        moves[index] = 1.0
        columns.append(trajectory(np.zeros(n), moves.reshape(Nu, p)))
    G = np.array(columns).T
    sq = np.sqrt(np.tile(q, N2))
    sr = np.sqrt(np.tile(r, Nu))
    lhs = np.vstack([sq[:, None] * G, np.diag(sr)])
    rhs = np.concatenate([-sq * free, np.zeros(Nu * p)])
    return np.linalg.lstsq(lhs, rhs, rcond=None)[0][:p]


@pytest.mark.parametrize("loop", es.LOOPS)
@pytest.mark.parametrize("point", POINTS)
def test_closed_loop_poles_equal_hand_built_closed_loop(loop, point):
    analysis = es.analyse_loop(loop, PAPER, point)
    A, B, q, r, N2, Nu = hand_models(loop, point, PAPER.sample_time)
    np.testing.assert_allclose(analysis.plant.A, A)
    np.testing.assert_allclose(analysis.plant.B, B)
    assert analysis.plant.dt == PAPER.sample_time
    # x(k+1) = A x + B u0(x), column by column from the brute-force minimiser
    closed = np.column_stack([A @ e + B @ brute_force_first_move(A, B, q, r, N2, Nu, e)
                              for e in np.eye(A.shape[0])])
    hand_poles = np.linalg.eigvals(closed)
    assert_same_roots(analysis.poles, hand_poles, rtol=1e-8, atol=1e-10)
    assert analysis.spectral_radius == pytest.approx(np.max(np.abs(hand_poles)), rel=1e-9)
    assert analysis.spectral_radius < 1


def test_hover_numbers():
    z = es.analyse_loop("height", PAPER, HOVER)
    xy = es.analyse_loop("xy", PAPER, HOVER)
    assert z.spectral_radius == pytest.approx(0.930814, abs=1e-6)
    assert xy.spectral_radius == pytest.approx(0.928472, abs=1e-6)
    assert -z.dominant_rate.number == pytest.approx(0.35848, abs=1e-5)
    # x and y are decoupled and identical
    np.testing.assert_allclose(xy.gain[0, 2:], 0, atol=1e-14)
    np.testing.assert_allclose(xy.gain[0, :2], xy.gain[1, 2:], rtol=1e-12)
    # complex pair: damping from |z| and angle, independently of control.damp
    p = xy.poles[np.argmax(xy.poles.imag)]
    s = np.log(p) / PAPER.sample_time
    assert np.max(xy.natural_frequency) == pytest.approx(abs(s), rel=1e-9)
    assert np.min(xy.damping) == pytest.approx(-s.real / abs(s), rel=1e-9)


@pytest.mark.parametrize("loop", es.LOOPS)
def test_controllability_rank_and_condition(loop):
    analysis = es.analyse_loop(loop, PAPER, HOVER)
    A, B = analysis.plant.A, analysis.plant.B
    ctrb = np.hstack([B, A @ B] + ([A @ A @ B, A @ A @ A @ B] if loop == "xy" else []))
    assert analysis.controllability_rank == A.shape[0]
    s = np.linalg.svd(ctrb, compute_uv=False)
    assert analysis.controllability_condition == pytest.approx(s[0] / s[-1], rel=1e-10)


def loop_response(analysis, channel, w):
    """L_i(e^{jωT}) with the other channel closed, evaluated by dense linear solves."""
    A, B, K, T = analysis.plant.A, analysis.plant.B, analysis.gain, analysis.plant.dt
    others = [j for j in range(B.shape[1]) if j != channel]
    A_i = A - B[:, others] @ K[others] if others else A
    n = A.shape[0]
    return np.array([(K[channel] @ np.linalg.solve(np.exp(1j * x * T) * np.eye(n) - A_i,
                                                  B[:, channel])) for x in w])


@pytest.mark.parametrize("loop", es.LOOPS)
def test_margins_against_frequency_sweep(loop):
    analysis = es.analyse_loop(loop, PAPER, HOVER)
    T = analysis.plant.dt
    w = np.linspace(1e-3, math.pi / T, 20001)
    L = loop_response(analysis, 0, w)
    # phase crossover of both loops is at the Nyquist frequency (z = −1): GM = 1/|L(−1)|
    assert abs(np.angle(L[-1], deg=True)) == pytest.approx(180.0, abs=1e-6)
    margin = analysis.margins[0]
    assert margin["gain_margin_upper"].number == pytest.approx(1 / abs(L[-1]), rel=1e-6)
    assert margin["gain_margin_lower"].number == 0.0
    crossing = np.argmin(np.abs(np.abs(L) - 1.0))
    assert margin["gain_crossover_rad_s"].number == pytest.approx(w[crossing], rel=1e-3)
    assert margin["phase_margin_deg"].number == pytest.approx(
        180 + np.angle(L[crossing], deg=True), abs=0.05)
    assert margin["stability_margin"].number == pytest.approx(np.min(np.abs(1 + L)), rel=1e-4)


@pytest.mark.parametrize("loop", es.LOOPS)
def test_sensitivity_peak_against_frequency_sweep(loop):
    analysis = es.analyse_loop(loop, PAPER, HOVER)
    A, B, K, T = analysis.plant.A, analysis.plant.B, analysis.gain, analysis.plant.dt
    n, p = B.shape
    peak = 0.0
    for x in np.linspace(1e-4, math.pi / T, 4001):
        L = K @ np.linalg.solve(np.exp(1j * x * T) * np.eye(n) - A + 0j, B)
        S = np.linalg.inv(np.eye(p) + L)
        peak = max(peak, np.linalg.svd(S, compute_uv=False)[0])
    assert analysis.sensitivity_peak.number == pytest.approx(peak, rel=1e-5)
    assert analysis.sensitivity_peak.number == pytest.approx(
        {"height": 1.86767, "xy": 1.26535}[loop], abs=1e-5)


def test_step_info_against_direct_recursion():
    analysis = es.analyse_loop("xy", PAPER, HOVER)
    A, B, K = analysis.plant.A, analysis.plant.B, analysis.gain
    x, r, out = np.zeros(4), np.array([1.0, 0, 0, 0]), []
    for _ in range(400):
        out.append(x[0])
        x = A @ x - B @ (K @ (x - r))
    out = np.array(out)
    np.testing.assert_allclose(analysis.step["position"], out, atol=1e-12)
    info = analysis.step["info"]
    assert info["Overshoot"].number == pytest.approx(100 * (out.max() - 1), rel=1e-6)
    assert info["Peak"].number == pytest.approx(out.max(), rel=1e-9)


@pytest.mark.parametrize("index", range(len(PAPER_NOTES_TABLE["T"])))
def test_sample_time_sweep_reproduces_paper_notes_table(index):
    T = PAPER_NOTES_TABLE["T"][index]
    rates = es.sample_time_sweep(PAPER, HOVER, np.array([T]))
    for loop in es.LOOPS:
        assert -rates[loop][0] == pytest.approx(PAPER_NOTES_TABLE[loop][index], abs=5.1e-4)


def test_frozen_time_along_synthetic_run():
    time = np.arange(0, 2.0001, 1e-3)
    tilt = 0.3 * np.sin(time)
    columns = {"plant.phi": tilt, "plant.theta": 0 * time,
               "mpc.U1": PAPER.m * PAPER.g * (1 + 0.5 * np.sin(time))}
    result = es.frozen_time_along_run(time, columns, PAPER)
    np.testing.assert_allclose(result.time, np.arange(0, 10) * 0.2, atol=1e-12)
    for k, t in enumerate(result.time):
        assert result.radius["height"][k] == pytest.approx(es.closed_loop_spectral_radius(
            "height", PAPER, es.OperatingPoint(1.0, 0.3 * math.sin(t))), rel=1e-12)
    worst = result.worst("xy")  # lowest thrust is the slowest x–y loop (see envelope)
    assert worst["U1_N"] == pytest.approx(result.U1.min())


def test_envelope_worst_case_is_at_the_edges():
    mg = PAPER.m * PAPER.g
    grid = es.envelope_grid(PAPER, np.linspace(0.1 * mg, 3 * mg, 7), np.radians([0, 40, 80]))
    assert np.all(np.diff(grid.radius_height) > 0)
    assert np.all(np.diff(grid.radius_xy) < 0)
    assert grid.radius_worst.shape == (3, 7)
    worst = grid.worst()
    assert worst["loop"] == "xy" and worst["U1_N"] == pytest.approx(0.1 * mg)
    assert worst["spectral_radius"] == pytest.approx(0.999146, abs=1e-6)
    assert grid.radius_height[-1] == pytest.approx(0.951374, abs=1e-5)
