"""Attitude loop against the analytic factorisation, a numerical Jacobian of the nonlinear law,
dense frequency sweeps and a direct simulation of the sampled loop."""

import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from quadcosim.analysis import attitude as att
from quadcosim.models.hinf import HinfAttitudeController, control_torque
from quadcosim.models.parameters import HinfParameters, InitialState, QuadrotorParameters
from quadcosim.models.plant import QuadrotorPlant
from quadcosim.models.rigid_body import coriolis_matrix, inertia_matrix

PAPER = HinfParameters()
NOMINAL = att.nominal_inertia(PAPER)


def assert_same_roots(actual, expected, rtol):
    distance = np.abs(np.asarray(actual)[:, None] - np.asarray(expected)[None, :])
    rows, cols = linear_sum_assignment(distance)
    np.testing.assert_allclose(np.asarray(actual)[rows], np.asarray(expected)[cols], rtol=rtol)


@pytest.mark.parametrize("eta, deta", [((0, 0, 0), (0, 0, 0)),
                                       ((0.3, -0.4, 1.0), (0, 0, 0)),
                                       ((0.2, 0.1, -0.5), (0.5, -0.3, 0.8))])
def test_poles_equal_analytic_roots(eta, deta):
    A, _ = att.closed_loop_matrices(PAPER, eta, deta)
    poles = np.linalg.eigvals(A)
    # independent: roots of (s + x_i) for eig(X), X = M⁻¹(C + I/ω_u²), and s² + k_d s + k_i
    M = np.array(inertia_matrix(eta[0], eta[1], *NOMINAL))
    C = np.array(coriolis_matrix(eta[0], eta[1], *deta, *NOMINAL))
    X = np.linalg.inv(M) @ (C + np.eye(3) / 0.7**2)
    kd, ki = math.sqrt(0.5**2 + 2 * 0.05 * 5) / 0.05, 5 / 0.05
    quadratic = [(-kd + s * np.sqrt(complex(kd * kd - 4 * ki))) / 2 for s in (1, -1)]
    expected = np.concatenate([-np.linalg.eigvals(X), quadratic * 3])
    assert_same_roots(poles, expected, rtol=1e-6)
    assert_same_roots(att.analytic_poles(PAPER, eta, deta), expected, rtol=1e-9)
    if not any(eta):
        assert sorted(poles.real)[:3] == pytest.approx([-1 / (0.49 * 0.004)] * 2
                                                       + [-1 / (0.49 * 0.0084)], rel=1e-9)


def nonlinear_jacobian(eta0, plant_inertia):
    """Central differences of the nonlinear loop (models' control law and rigid body) in
    x = (∫e, e, ė) with a constant reference η_d = η0, plus ∂/∂τ_d."""
    def f(x, tau_d):
        ie, e, de = x[:3], x[3:6], x[6:]
        eta, deta = eta0 - e, -de
        tau = np.array(control_torque(PAPER, eta, deta, e, de, ie, (0, 0, 0)))
        M = np.array(inertia_matrix(eta[0], eta[1], *plant_inertia))
        C = np.array(coriolis_matrix(eta[0], eta[1], *deta, *plant_inertia))
        ddeta = np.linalg.solve(M, tau + tau_d - C @ deta)
        return np.concatenate([e, de, -ddeta])

    eps = 1e-6
    zero9, zero3 = np.zeros(9), np.zeros(3)
    A = np.array([(f(zero9 + eps * v, zero3) - f(zero9 - eps * v, zero3)) / (2 * eps)
                  for v in np.eye(9)]).T
    B = np.array([(f(zero9, eps * v) - f(zero9, -eps * v)) / (2 * eps) for v in np.eye(3)]).T
    return A, B


@pytest.mark.parametrize("scale", [1.0, 1.2, 0.8])
def test_linear_model_equals_jacobian_of_nonlinear_loop(scale):
    eta0 = np.array([0.25, -0.35, 0.9])
    inertia = tuple(scale * v for v in NOMINAL)
    A, B = att.closed_loop_matrices(PAPER, eta0, plant_inertia=inertia)
    A_fd, B_fd = nonlinear_jacobian(eta0, inertia)
    np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(B, B_fd, rtol=1e-6, atol=1e-6)


def sweep_peak(sys, w):
    A, B, C = sys.A, sys.B, sys.C
    n = A.shape[0]
    return max(np.linalg.svd(C @ np.linalg.solve(1j * x * np.eye(n) - A, B),
                             compute_uv=False)[0] for x in w)


@pytest.mark.parametrize("scale", [1.0, 1.2, 0.8])
def test_hinf_norm_equals_frequency_sweep(scale):
    inertia = tuple(scale * v for v in NOMINAL)
    w = np.concatenate([[0.0], np.geomspace(1e-3, 1e4, 3000)])
    sys_z = att.disturbance_to_z(PAPER, 1.0, plant_inertia=inertia)
    norm, frequency = att.hinf_norm(sys_z)
    swept = sweep_peak(sys_z, w)
    assert norm == pytest.approx(swept, rel=1e-5)
    assert norm >= swept * (1 - 1e-9)  # the sweep can only underestimate
    sys_e = att.torque_to_angle_error(PAPER, plant_inertia=inertia)
    assert att.hinf_norm(sys_e)[0] == pytest.approx(sweep_peak(sys_e, w), rel=1e-5)


@pytest.mark.parametrize("gamma", [0.8, 1.0, 3.0])
def test_nominal_norm_equals_design_level(gamma):
    """Matched model at rest: ‖T_zω‖∞ = ω_u √(1 + ω_u² ω₁²/ρ²) = γ (peak at ω = 0)."""
    rho = att.rho_for_gamma(PAPER, gamma)
    assert 0.7 * math.sqrt(1 + 0.49 * 0.05**2 / rho**2) == pytest.approx(gamma, rel=1e-12)
    for eta in [(0, 0, 0), (0.4, -0.2, 1.0)]:
        assert att.hinf_norm(att.disturbance_to_z(PAPER, gamma, eta))[0] == pytest.approx(
            gamma, rel=1e-7)
    with pytest.raises(ValueError, match="gamma"):
        att.rho_for_gamma(PAPER, 0.7)


def test_inertia_mismatch_effect_on_norm_and_poles():
    cases = {s: att.attitude_case(PAPER, str(s), s) for s in (1.0, 1.2, 0.8)}
    assert cases[1.2].hinf_z.number == pytest.approx(1.006866, abs=2e-6)  # exceeds γ by 0.7 %
    assert cases[0.8].hinf_z.number == pytest.approx(1.0, abs=1e-6)
    for case in cases.values():
        assert np.max(case.poles.real) < -8.5
    # the fast poles scale with 1/inertia
    assert np.min(cases[0.8].poles.real) == pytest.approx(-642.164, abs=1e-3)
    assert np.min(cases[1.2].poles.real) == pytest.approx(-422.203, abs=1e-3)


def test_largest_stable_step_values():
    h = att.largest_stable_step(PAPER).number
    assert h == pytest.approx(3.7913e-3, abs=1e-7)
    assert att.sampled_spectral_radius(PAPER, 0.999 * h) < 1 < att.sampled_spectral_radius(
        PAPER, 1.001 * h)
    low = att.largest_stable_step(PAPER, plant_inertia=tuple(0.8 * v for v in NOMINAL)).number
    assert low == pytest.approx(3.0330e-3, abs=1e-7)


def direct_simulation_growth(step, inertia_scale=1.0, steps=400, amplitude=1e-9):
    """|η| after ``steps`` samples / initial, with the models' sampled controller (ZOH) and the
    nonlinear plant (RK4, 0.05 ms) at a tiny perturbation about hover."""
    params = QuadrotorParameters().with_inertia_scale(inertia_scale)
    plant = QuadrotorPlant(params, InitialState(z=0.0, phi=amplitude, theta=-amplitude,
                                                psi=amplitude), internal_step=5e-5)
    controller = HinfAttitudeController(PAPER, step)
    thrust = params.m * params.g
    for _ in range(steps):
        s = plant.state
        plant.step(step, thrust, controller.compute((0.0, 0.0, 0.0), s[6:9], s[9:12]))
    return np.max(np.abs(plant.state[6:12])) / amplitude


@pytest.mark.parametrize("scale", [1.0, 0.8])
def test_largest_stable_step_agrees_with_direct_simulation(scale):
    h = att.largest_stable_step(PAPER, plant_inertia=tuple(scale * v for v in NOMINAL)).number
    assert direct_simulation_growth(0.98 * h, scale) < 1.0
    assert direct_simulation_growth(1.02 * h, scale) > 1e3


def test_sampled_matrix_matches_one_step_of_the_controller():
    """One sample of the transition matrix equals one step of the models' controller + exact
    ZOH plant (linear, at rest), from a random state."""
    rng = np.random.default_rng(5)
    h = 2e-3
    Phi = att.sampled_loop_matrix(PAPER, h)
    integral, eta, deta = (rng.normal(0, 1e-7, 3) for _ in range(3))
    controller = HinfAttitudeController(PAPER, h)
    controller.initialised = True
    controller.eta_d, controller.deta_d, controller.integral = [0.0] * 3, [0.0] * 3, list(integral)
    # reference filter at rest at 0 with r = 0 gives η̈_d = 0
    tau = np.array(controller.compute((0, 0, 0), tuple(eta), tuple(deta)))
    J = np.array(NOMINAL)
    expected = np.concatenate([integral - h * eta, eta + h * deta + 0.5 * h * h * tau / J,
                               deta + h * tau / J])
    np.testing.assert_allclose(Phi @ np.concatenate([integral, eta, deta]), expected,
                               rtol=1e-8, atol=1e-20)
