"""Nonlinear H∞ attitude controller against eq. 41, analytic poles and direct simulation."""

from dataclasses import replace as dataclasses_replace

import numpy as np
import pytest

from quadcosim.models.hinf import (
    HinfAttitudeController,
    ReferenceFilter,
    control_torque,
    gain_matrices,
)
from quadcosim.models.parameters import (
    HinfParameters,
    InitialState,
    ParameterError,
    QuadrotorParameters,
)
from quadcosim.models.plant import QuadrotorPlant
from quadcosim.models.rigid_body import coriolis_matrix, inertia_matrix

RNG = np.random.default_rng(41)
PAPER = HinfParameters()


def test_scalar_gains_are_eq41():
    assert PAPER.kd == pytest.approx(np.sqrt(0.5**2 + 2 * 0.05 * 5) / 0.05)
    assert PAPER.ki == pytest.approx(100.0)


def test_law_equals_literal_eq40_eq41_with_matrix_gains():
    """τ = M(η̈_d + K_D ė + K_P e + K_I ∫e) + C η̇ with K from eq. 41 computed by numpy."""
    p = PAPER
    for _ in range(50):
        eta, deta = RNG.uniform(-1, 1, 3), RNG.normal(0, 2, 3)
        e, de, ie, dd = (RNG.normal(0, s, 3) for s in (0.1, 0.5, 0.05, 3.0))
        M = np.array(inertia_matrix(eta[0], eta[1], p.Ixx, p.Iyy, p.Izz))
        C = np.array(coriolis_matrix(eta[0], eta[1], *deta, p.Ixx, p.Iyy, p.Izz))
        KD, KP, KI = gain_matrices(M, C, p)
        expected = M @ (dd + KD @ de + KP @ e + KI @ ie) + C @ deta
        np.testing.assert_allclose(control_torque(p, eta, deta, e, de, ie, dd), expected,
                                   rtol=1e-10, atol=1e-13)


def closed_loop_jacobian(eta0, params, plant_params):
    """Linearised continuous closed loop x = (∫e, η, η̇) about (0, η0, 0), η_d = η0."""
    def f(x):
        ie, eta, deta = x[:3], x[3:6], x[6:]
        e, de = eta0 - eta, -deta
        tau = control_torque(params, eta, deta, e, de, ie, (0.0, 0.0, 0.0))
        M = np.array(inertia_matrix(eta[0], eta[1], plant_params.Ixx, plant_params.Iyy,
                                    plant_params.Izz))
        C = np.array(coriolis_matrix(eta[0], eta[1], *deta, plant_params.Ixx, plant_params.Iyy,
                                     plant_params.Izz))
        return np.concatenate([e, deta, np.linalg.solve(M, tau - C @ deta)])

    x0 = np.concatenate([np.zeros(3), eta0, np.zeros(3)])
    eps = 1e-6
    return np.array([(f(x0 + eps * v) - f(x0 - eps * v)) / (2 * eps) for v in np.eye(9)]).T


def assert_same_roots(actual, expected, rtol):
    """Equal multisets of complex numbers (matched by a minimum-distance assignment)."""
    from scipy.optimize import linear_sum_assignment

    distance = np.abs(np.asarray(actual)[:, None] - np.asarray(expected)[None, :])
    rows, cols = linear_sum_assignment(distance)
    np.testing.assert_allclose(np.asarray(actual)[rows], np.asarray(expected)[cols], rtol=rtol)


@pytest.mark.parametrize("eta0", [(0.0, 0.0, 0.0), (0.3, -0.4, 1.0)])
def test_linearised_attitude_loop_poles_are_the_analytic_roots(eta0):
    eta0 = np.array(eta0)
    p = PAPER
    poles = np.linalg.eigvals(closed_loop_jacobian(eta0, p, p))
    # (sI + X)(s²I + k_d s I + k_i I): X = M⁻¹/ω_u² at rest (C = 0)
    M = np.array(inertia_matrix(eta0[0], eta0[1], p.Ixx, p.Iyy, p.Izz))
    X_eigs = np.linalg.eigvals(np.linalg.inv(M) / p.wu**2)
    quadratic = np.roots([1.0, p.kd, p.ki])
    expected = np.concatenate([-X_eigs, np.repeat(quadratic, 3)])
    assert np.all(poles.real < 0)
    assert_same_roots(poles, expected, rtol=1e-6)
    if not eta0.any():
        np.testing.assert_allclose(sorted(-X_eigs.real)[:2], [-1 / (0.49 * 0.004)] * 2)


def test_loop_stays_stable_with_20_percent_inertia_mismatch():
    for scale in (0.8, 1.2):
        plant = QuadrotorParameters().with_inertia_scale(scale)
        poles = np.linalg.eigvals(closed_loop_jacobian(np.zeros(3), PAPER, plant))
        assert np.all(poles.real < 0)


def test_reference_filter_matches_continuous_step_response():
    w, h = 20.0, 1e-3
    f = ReferenceFilter(w, 1.0, h)
    pos, vel = 0.0, 0.0
    for _ in range(100):
        pos, vel = f.advance(pos, vel, 1.0)
    t = 0.1  # critically damped: 1 − (1 + ωt) e^{−ωt}
    assert pos == pytest.approx(1 - (1 + w * t) * np.exp(-w * t), abs=1e-13)
    assert vel == pytest.approx(w * w * t * np.exp(-w * t), abs=1e-11)


def test_sampled_controller_tracks_and_rejects_a_moment_step_with_no_steady_error():
    h = 1e-3
    plant = QuadrotorPlant(QuadrotorParameters().with_inertia_scale(1.2))
    p = plant.params
    ctrl = HinfAttitudeController(PAPER, h)
    ref = (0.1, -0.05, 0.8)
    for k in range(6000):
        s = plant.state
        tau = ctrl.compute(ref, s[6:9], s[9:12])
        dist = (0.0, 1.0, 0.0) if k >= 3000 else (0.0, 0.0, 0.0)
        plant.step(h, p.m * p.g, tau, dist_torque=dist)
    np.testing.assert_allclose(plant.state[6:9], ref, atol=1e-6)


def test_state_round_trip():
    ctrl = HinfAttitudeController(PAPER, 1e-3)
    for _ in range(10):
        ctrl.compute((0.1, 0.2, 0.3), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    saved = ctrl.get_state()
    a = [ctrl.compute((0.1, 0.2, 0.3), (0.01, 0.0, 0.0), (0.0, 0.1, 0.0)) for _ in range(5)]
    ctrl.set_state(saved)
    b = [ctrl.compute((0.1, 0.2, 0.3), (0.01, 0.0, 0.0), (0.0, 0.1, 0.0)) for _ in range(5)]
    assert a == b


@pytest.mark.parametrize("field", ["w1", "wu", "Ixx", "ref_filter_omega"])
def test_bad_parameters(field):
    with pytest.raises(ParameterError, match=field):
        HinfAttitudeController(HinfParameters(**{field: -1.0}), 1e-3)


# -- torque limits and anti-windup ----------------------------------------------------------

def test_saturation_and_conditional_integration_truth_table():
    from quadcosim.models.hinf import saturate_with_anti_windup

    bounds = (1.0, 1.0, 0.1)
    tau, e = (2.0, -2.0, 0.05), (0.1, 0.1, -0.3)
    clipped, integrate = saturate_with_anti_windup(tau, e, bounds, anti_windup=True)
    assert clipped == (1.0, -1.0, 0.05)
    # roll: saturated high and e > 0 would push further: hold; pitch: saturated low but
    # e > 0 pulls back: integrate; yaw: not saturated: integrate
    assert integrate == (False, True, True)
    assert saturate_with_anti_windup(tau, e, bounds, anti_windup=False)[1] == (True,) * 3


def test_torque_limited_controller_never_exceeds_its_bounds_and_holds_the_integral():
    params = HinfParameters(torque_limits=True, tau_max=(0.2, 0.2, 0.05), anti_windup=True)
    ctrl = HinfAttitudeController(params, 1e-3)
    windup = HinfAttitudeController(dataclasses_replace(params, anti_windup=False), 1e-3)
    plant = QuadrotorPlant(QuadrotorParameters())
    for _ in range(300):  # a 0.5 rad yaw step: the yaw moment saturates
        s = plant.state
        tau = ctrl.compute((0.0, 0.0, 1.0), s[6:9], s[9:12])
        windup.compute((0.0, 0.0, 1.0), s[6:9], s[9:12])
        assert all(abs(tau[i]) <= params.tau_max[i] for i in range(3))
        plant.step(1e-3, 0.74 * 9.81, tau)
    assert abs(tau[2]) == pytest.approx(0.05)
    # the first step has e = 0 (the filter starts at the measured attitude) and from the
    # second on the yaw moment is saturated with e·τ > 0: the integral is held at 0, while
    # without anti-windup the whole 0.3 s of error is integrated
    assert ctrl.integral[2] == 0.0
    assert windup.integral[2] > 0.05


def test_anti_windup_needs_torque_limits():
    with pytest.raises(ParameterError, match="anti_windup"):
        HinfAttitudeController(HinfParameters(anti_windup=True), 1e-3)
    with pytest.raises(ParameterError, match="tau_max_psi"):
        HinfAttitudeController(HinfParameters(torque_limits=True, tau_max=(1.0, 1.0, 0.0)),
                               1e-3)


def test_moment_step_leaves_the_integral_at_minus_wu2_tau_over_ki():
    """At rest after a persistent moment step τ_d the law balances it with its integral term
    k_i ∫e / ω_u² (C = 0 at rest): ∫e = −ω_u² τ_d / k_i (the velocity kick of the analysis)."""
    params = HinfParameters()
    ctrl = HinfAttitudeController(params, 1e-3)
    plant = QuadrotorPlant(QuadrotorParameters(), InitialState(psi=0.0))
    for _ in range(5000):
        s = plant.state
        tau = ctrl.compute((0.0, 0.0, 0.0), s[6:9], s[9:12])
        plant.step(1e-3, 0.74 * 9.81, tau, dist_torque=(1.0, 0.0, 0.0))
    assert ctrl.integral[0] == pytest.approx(-params.wu**2 * 1.0 / params.ki, rel=1e-6)
