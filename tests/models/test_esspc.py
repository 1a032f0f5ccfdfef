"""E-SSPC: prediction matrices, optimal moves against a brute-force minimiser, eq. 19."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from quadcosim.models.esspc import (
    ESSPCController,
    first_move_gain,
    height_error_model,
    prediction_matrices,
    receding_horizon_moves,
    stacked_weights,
    tilt_from_virtual_inputs,
    xy_error_model,
)
from quadcosim.models.parameters import MAX_HORIZON, ESSPCParameters, ParameterError
from quadcosim.models.trajectories import FigureEight, Helix, Hover

RNG = np.random.default_rng(27)


def simulate_error_model(A, B, x0, moves, N2, Nu):
    """x̃(k+1..k+N2) by stepping the model, the input held after the control horizon."""
    p = B.shape[1]
    x, out = np.array(x0, dtype=float), []
    for j in range(N2):
        u = moves[min(j, Nu - 1) * p:(min(j, Nu - 1) + 1) * p]
        x = A @ x + B @ u
        out.append(x)
    return np.concatenate(out)


@pytest.mark.parametrize("N2,Nu", [(3, 3), (5, 2), (4, 1)])
def test_prediction_matrices_equal_stepping_the_model(N2, Nu):
    A, B = xy_error_model(0.2, 0.74, 7.0)
    P, H = prediction_matrices(A, B, N2, Nu)
    for _ in range(10):
        x0, moves = RNG.normal(size=4), RNG.normal(size=2 * Nu)
        np.testing.assert_allclose(P @ x0 + H @ moves,
                                   simulate_error_model(A, B, x0, moves, N2, Nu), atol=1e-12)


def test_first_move_equals_brute_force_minimiser_for_random_B():
    for trial in range(20):
        T = RNG.uniform(0.05, 0.5)
        N2 = int(RNG.integers(1, 6))
        Nu = int(RNG.integers(1, N2 + 1))
        if trial % 2:
            A, B = height_error_model(T, 0.74, *RNG.uniform(-0.5, 0.5, 2))
            q, r = RNG.uniform(0.1, 5, 2), RNG.uniform(0.001, 0.1, 1)
        else:
            A, B = xy_error_model(T, 0.74, RNG.uniform(3, 12))
            q, r = RNG.uniform(0.1, 5, 4), RNG.uniform(1, 100, 2)
        n, p = B.shape
        x0 = RNG.normal(size=n)
        x_ref, u_ref = RNG.normal(0, 0.1, N2 * n), RNG.normal(0, 0.1, Nu * p)

        def cost(moves):
            err = simulate_error_model(A, B, x0, moves, N2, Nu) - x_ref
            du = moves - u_ref
            return (np.sum(np.kron(np.ones(N2), q) * err**2)
                    + np.sum(np.kron(np.ones(Nu), r) * du**2))

        brute = minimize(cost, np.zeros(Nu * p), method="BFGS",
                         options={"gtol": 1e-12, "maxiter": 10000}).x
        P, H = prediction_matrices(A, B, N2, Nu)
        Q, R = stacked_weights(q, r, N2, Nu)
        moves = receding_horizon_moves(P, H, Q, R, x0, x_ref, u_ref)
        np.testing.assert_allclose(moves[:p], brute[:p], rtol=1e-5, atol=1e-7)
        if not x_ref.any():
            np.testing.assert_allclose(-first_move_gain(P, H, Q, R, p) @ x0, moves[:p])


def test_height_model_is_euler_discretisation_of_double_integrator():
    T, m = 0.2, 0.74
    A, B = height_error_model(T, m, 0.0, 0.0)
    # one Euler step of z̈ = U/m from (z, w) = (1, 2) with U = 3
    np.testing.assert_allclose(A @ [1.0, 2.0] + B[:, 0] * 3.0, [1 + T * 2, 2 + T * 3 / m])


def test_tilt_inversion_reproduces_eq19():
    for _ in range(100):
        phi, theta, psi = RNG.uniform(-0.6, 0.6), RNG.uniform(-0.6, 0.6), RNG.uniform(-3, 3)
        ux = math.cos(psi) * math.sin(theta) * math.cos(phi) + math.sin(psi) * math.sin(phi)
        uy = math.sin(psi) * math.sin(theta) * math.cos(phi) - math.cos(psi) * math.sin(phi)
        np.testing.assert_allclose(tilt_from_virtual_inputs(ux, uy, psi, 1.5), (phi, theta),
                                   atol=1e-12)


def test_on_the_reference_the_controller_applies_the_reference_inputs():
    traj = Helix()
    params = ESSPCParameters()
    ctrl = ESSPCController(params, traj)
    t = 3.0
    ref = traj.evaluate(t)
    state = (*ref.position, *ref.velocity, 0.0, 0.0, traj.yaw, 0.0, 0.0, 0.0)
    out = ctrl.compute(t, state)
    v_next = np.array(traj.evaluate(t + params.sample_time).velocity)
    a_mean = (v_next - np.array(ref.velocity)) / params.sample_time
    assert out.U1 == pytest.approx(params.m * (params.g + a_mean[2]))
    assert out.ux == pytest.approx(params.m * a_mean[0] / out.U1, abs=1e-12)
    assert out.uy == pytest.approx(params.m * a_mean[1] / out.U1, abs=1e-12)
    assert (out.x_ref, out.y_ref, out.z_ref) == ref.position


def test_hover_error_moves_the_vehicle_towards_the_reference():
    ctrl = ESSPCController(ESSPCParameters(), Hover(1.0, -1.0, 2.0, 0.3))
    out = ctrl.compute(0.0, (0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0.3, 0, 0, 0))
    assert out.U1 > 0.74 * 9.81  # climb
    assert out.ux > 0 and out.uy < 0  # towards +x, -y


@pytest.mark.parametrize("field,value", [("N2_z", 0), ("Nu_xy", 4), ("sample_time", 0.0),
                                         ("Rz", 0.0), ("m", -1.0), ("N2_xy", 201),
                                         ("N2_z", 10**9)])
def test_bad_parameters(field, value):
    with pytest.raises(ParameterError, match=field):
        ESSPCController(ESSPCParameters(**{field: value}), Hover())


def test_longest_horizon_is_accepted():
    params = ESSPCParameters(N2_z=MAX_HORIZON, Nu_z=MAX_HORIZON, N2_xy=MAX_HORIZON,
                             Nu_xy=MAX_HORIZON)
    out = ESSPCController(params, Hover(0.0, 0.0, 1.0)).compute(0.0, (0.0,) * 12)
    assert math.isfinite(out.U1) and out.U1 > 0.74 * 9.81  # climbs to the hover height


def test_constrained_moves_equal_a_bounded_brute_force_minimiser():
    from scipy.optimize import Bounds

    from quadcosim.models.esspc import constrained_moves

    for _ in range(15):
        A, B = xy_error_model(0.2, 0.74, RNG.uniform(4, 10))
        N2, Nu = 3, int(RNG.integers(1, 4))
        q, r = RNG.uniform(0.5, 5, 4), RNG.uniform(1, 100, 2)
        P, H = prediction_matrices(A, B, N2, Nu)
        Q, R = stacked_weights(q, r, N2, Nu)
        x0 = RNG.normal(0, 1.0, 4)
        lower, upper = -RNG.uniform(0.01, 0.2, 2 * Nu), RNG.uniform(0.01, 0.2, 2 * Nu)

        def cost(moves):
            err = P @ x0 + H @ moves
            return err @ Q @ err + moves @ R @ moves

        brute = minimize(cost, np.zeros(2 * Nu), method="L-BFGS-B", bounds=Bounds(lower, upper),
                         options={"ftol": 1e-15, "gtol": 1e-12}).x
        moves = constrained_moves(P, H, Q, R, x0, lower, upper)
        np.testing.assert_allclose(moves, brute, atol=1e-6)
        assert np.all(moves >= lower - 1e-12) and np.all(moves <= upper + 1e-12)
    # with bounds that do not bind, the QP gives the closed form of eq. 27
    big = np.full(2 * Nu, 1e6)
    np.testing.assert_allclose(constrained_moves(P, H, Q, R, x0, -big, big),
                               receding_horizon_moves(P, H, Q, R, x0), atol=1e-10)


def test_constrained_controller_respects_thrust_and_tilt_bounds():
    params = ESSPCParameters(constrained=True, U1_min=5.0, U1_max=8.0, max_tilt=0.1)
    ctrl = ESSPCController(params, Hover(3.0, -3.0, 3.0))
    out = ctrl.compute(0.0, (0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert out.U1 == pytest.approx(8.0)  # far below the set-point: full thrust
    assert abs(out.ux) <= math.sin(0.1) + 1e-12 and abs(out.uy) <= math.sin(0.1) + 1e-12
    assert abs(out.ux) == pytest.approx(math.sin(0.1))
    free = ESSPCController(ESSPCParameters(), Hover(3.0, -3.0, 3.0)).compute(
        0.0, (0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert free.U1 > 8.0


def test_bad_thrust_bounds():
    with pytest.raises(ParameterError, match="U1_max"):
        ESSPCParameters(U1_min=5.0, U1_max=4.0).validate()


# -- enhanced mode: feed-forward lead and disturbance observer ------------------------------

def test_feedforward_lead_uses_the_mean_path_acceleration_over_the_advanced_interval():
    """On the reference, u_ref = m ā/U1 with ā the mean of the analytic acceleration over
    [t + d, t + T + d] (integrated numerically), the thrust's over [t, t + T]."""
    from scipy.integrate import quad

    traj = FigureEight(1.5, 0.6, 1.5, 0.0)
    params = ESSPCParameters(sample_time=0.1, feedforward_lead=0.1)
    t, T, d = 7.3, 0.1, 0.1
    ref = traj.evaluate(t)
    out = ESSPCController(params, traj).compute(
        t, (*ref.position, *ref.velocity, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    mean = [quad(lambda s, i=i: traj.evaluate(s).acceleration[i], t + d, t + T + d)[0] / T
            for i in range(2)]
    thrust_mean = quad(lambda s: traj.evaluate(s).acceleration[2], t, t + T)[0] / T
    assert out.U1 == pytest.approx(params.m * (params.g + thrust_mean), rel=1e-12)
    assert out.ux == pytest.approx(params.m * mean[0] / out.U1, rel=1e-9)
    assert out.uy == pytest.approx(params.m * mean[1] / out.U1, rel=1e-9)


def test_zero_lead_and_no_observer_is_the_paper_law_bit_for_bit():
    traj = Helix()
    paper = ESSPCController(ESSPCParameters(), traj)
    explicit = ESSPCController(ESSPCParameters(feedforward_lead=0.0, disturbance_observer=False,
                                               observer_time_constant=0.7), traj)
    for k in range(20):
        state = tuple(RNG.normal(0, 0.3, 12))
        assert paper.compute(0.2 * k, state) == explicit.compute(0.2 * k, state)
    assert paper.get_state() is None


def test_thrust_acceleration_is_the_third_column_of_eq1():
    from quadcosim.models.esspc import thrust_acceleration
    from quadcosim.models.rigid_body import rotation_matrix

    for _ in range(20):
        phi, theta, psi = RNG.uniform(-1, 1, 3)
        U1, m = RNG.uniform(1, 15), RNG.uniform(0.5, 2)
        R = np.array(rotation_matrix(phi, theta, psi))
        np.testing.assert_allclose(thrust_acceleration(U1, m, phi, theta, psi),
                                   U1 / m * R[:, 2], rtol=1e-13, atol=1e-15)


def test_observer_recovers_a_constant_disturbance_from_exact_samples():
    """A vehicle under constant thrust and attitude plus d: the velocity changes by
    (a_T + d − g e3) Δt; the estimate converges to d with e^(−Δt/τ) per sample."""
    from quadcosim.models.esspc import DisturbanceObserver, thrust_acceleration

    m, g, tau, dt = 0.74, 9.81, 0.3, 0.1
    eta, U1 = (0.05, -0.02, 0.4), 7.4
    d = np.array([0.3, -0.2, 0.5])
    a = np.array(thrust_acceleration(U1, m, *eta)) + d - np.array([0, 0, g])
    observer = DisturbanceObserver(m, g, tau)
    v = np.zeros(3)
    for k in range(40):
        estimate = observer.update(k * dt, tuple(v), eta)
        observer.hold(U1, eta)
        expected = d * (1.0 - math.exp(-dt / tau) ** k)
        np.testing.assert_allclose(estimate, expected, rtol=1e-9, atol=1e-12)
        v = v + a * dt
    saved = observer.get_state()
    again = DisturbanceObserver(m, g, tau)
    again.set_state(saved)
    assert again.update(40 * dt, tuple(v), eta) == observer.update(40 * dt, tuple(v), eta)


def test_observer_ignores_a_repeated_sample_instant():
    from quadcosim.models.esspc import DisturbanceObserver

    observer = DisturbanceObserver(0.74, 9.81, 0.3)
    observer.update(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    observer.hold(7.0, (0.0, 0.0, 0.0))
    assert observer.update(0.0, (5.0, 5.0, 5.0), (0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("field,value", [("feedforward_lead", -0.1),
                                         ("observer_time_constant", 0.0)])
def test_bad_enhanced_parameters(field, value):
    with pytest.raises(ParameterError, match=field):
        ESSPCParameters(**{field: value}).validate()
