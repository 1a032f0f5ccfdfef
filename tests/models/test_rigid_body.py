"""M(η), C(η, η̇) and the plant's rotational dynamics against independent computations."""

import numpy as np
import pytest

from quadcosim.models.parameters import QuadrotorParameters
from quadcosim.models.plant import QuadrotorPlant, generalised_to_body
from quadcosim.models.rigid_body import (
    coriolis_matrix,
    euler_rate_matrix,
    inertia_matrix,
    rotation_matrix,
    solve_symmetric3,
)

RNG = np.random.default_rng(20081)
INERTIA = (0.004, 0.0047, 0.0084)  # distinct moments so that no term cancels by symmetry


def random_attitudes(n=50):
    for _ in range(n):
        eta = RNG.uniform([-1.2, -1.2, -np.pi], [1.2, 1.2, np.pi])
        deta = RNG.normal(0.0, 2.0, 3)
        yield eta, deta


def W_numpy(phi, theta):
    """W from eq. 4 by inverting the printed matrix numerically."""
    sp, cp, t, sec = np.sin(phi), np.cos(phi), np.tan(theta), 1 / np.cos(theta)
    W_inv = np.array([[1, sp * t, cp * t], [0, cp, -sp], [0, sp * sec, cp * sec]])
    return np.linalg.inv(W_inv)


def test_euler_rate_matrix_inverts_eq4():
    for eta, _ in random_attitudes():
        np.testing.assert_allclose(euler_rate_matrix(eta[0], eta[1]), W_numpy(eta[0], eta[1]),
                                   atol=1e-12)


def test_inertia_matrix_is_Wt_J_W():
    J = np.diag(INERTIA)
    for eta, _ in random_attitudes():
        W = W_numpy(eta[0], eta[1])
        np.testing.assert_allclose(inertia_matrix(eta[0], eta[1], *INERTIA), W.T @ J @ W,
                                   atol=1e-15)


def numeric_christoffel(eta, deta, eps=1e-6):
    """C from central differences of M: C_ij = Σ_k ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk) η̇_k."""
    dM = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        Mp = np.array(inertia_matrix(*(eta + e)[:2], *INERTIA))
        Mm = np.array(inertia_matrix(*(eta - e)[:2], *INERTIA))
        dM.append((Mp - Mm) / (2 * eps))
    dM = np.array(dM)  # dM[k, i, j] = ∂M_ij/∂η_k
    C = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = sum(0.5 * (dM[k, i, j] + dM[j, i, k] - dM[i, j, k]) * deta[k]
                          for k in range(3))
    return C


def test_coriolis_matrix_equals_christoffel_symbols_of_M():
    for eta, deta in random_attitudes():
        np.testing.assert_allclose(coriolis_matrix(*eta[:2], *deta, *INERTIA),
                                   numeric_christoffel(eta, deta), atol=1e-9)


def test_Mdot_minus_2C_is_skew_symmetric():
    for eta, deta in random_attitudes():
        eps = 1e-6
        Mdot = (np.array(inertia_matrix(*(eta + eps * deta)[:2], *INERTIA))
                - np.array(inertia_matrix(*(eta - eps * deta)[:2], *INERTIA))) / (2 * eps)
        N = Mdot - 2 * np.array(coriolis_matrix(*eta[:2], *deta, *INERTIA))
        np.testing.assert_allclose(N, -N.T, atol=1e-9)


def newton_euler_eta_ddot(eta, deta, tau_eta, inertia):
    """η̈ from J ω̇ + ω × Jω = τ_body with ω = W η̇ and τ_η = Wᵀ τ_body."""
    J = np.diag(inertia)
    W = W_numpy(eta[0], eta[1])
    omega = W @ deta
    tau_body = np.linalg.solve(W.T, tau_eta)
    omega_dot = np.linalg.solve(J, tau_body - np.cross(omega, J @ omega))
    eps = 1e-7  # Ẇ η̇ by a central difference along the motion
    W_dot = (W_numpy(*(eta + eps * deta)[:2]) - W_numpy(*(eta - eps * deta)[:2])) / (2 * eps)
    return np.linalg.solve(W, omega_dot - W_dot @ deta)


def test_plant_rotational_dynamics_match_newton_euler():
    params = QuadrotorParameters(Ixx=INERTIA[0], Iyy=INERTIA[1], Izz=INERTIA[2])
    plant = QuadrotorPlant(params)
    for eta, deta in random_attitudes():
        tau = RNG.normal(0.0, 0.05, 3)
        state = (0, 0, 0, 0, 0, 0, *eta, *deta)
        ds = plant.derivatives(state, 7.0, tuple(tau), (0.0, 0.0, 0.0))
        np.testing.assert_allclose(ds[9:], newton_euler_eta_ddot(eta, deta, tau, INERTIA),
                                   rtol=1e-6, atol=1e-6)


def test_translational_dynamics_are_R_e3_thrust():
    plant = QuadrotorPlant()
    p = plant.params
    for eta, deta in random_attitudes():
        U1, force = 6.3, RNG.normal(0.0, 1.0, 3)
        ds = plant.derivatives((0, 0, 0, 0.1, 0.2, 0.3, *eta, *deta), U1, (0, 0, 0), tuple(force))
        R = np.array(rotation_matrix(*eta))
        expected = (R @ np.array([0, 0, U1]) + force) / p.m - np.array([0, 0, p.g])
        np.testing.assert_allclose(ds[3:6], expected, atol=1e-12)
        np.testing.assert_allclose(ds[:3], (0.1, 0.2, 0.3))


def test_rotation_matrix_is_orthonormal_zyx():
    for eta, _ in random_attitudes(10):
        R = np.array(rotation_matrix(*eta))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        phi, theta, psi = eta
        Rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        Ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0],
                       [-np.sin(theta), 0, np.cos(theta)]])
        Rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-14)


def test_solve_symmetric3_and_body_torque_map():
    for eta, _ in random_attitudes(20):
        M = np.array(inertia_matrix(*eta[:2], *INERTIA))
        b = RNG.normal(size=3)
        np.testing.assert_allclose(solve_symmetric3(tuple(map(tuple, M)), tuple(b)),
                                   np.linalg.solve(M, b), rtol=1e-10)
        W = W_numpy(*eta[:2])
        np.testing.assert_allclose(generalised_to_body(*eta[:2], tuple(b)),
                                   np.linalg.solve(W.T, b), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 0.7])
def test_inertia_matrix_positive_definite(theta):
    M = np.array(inertia_matrix(0.3, theta, *INERTIA))
    assert np.all(np.linalg.eigvalsh(M) > 0)
