"""The fixed-order linear algebra (models/fixed_order.py): each function against numpy's LAPACK
to rounding, and against a scalar loop in the order its docstring states to the last bit (the
order a C twin must follow); the E-SSPC's horizon problem against the textbook normal
equations of eqs. 24–27 and the QP."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadcosim.models import fixed_order
from quadcosim.models.esspc import (
    HorizonProblem,
    constrained_moves,
    height_error_model,
    prediction_matrices,
    receding_horizon_moves,
    stacked_weights,
    xy_error_model,
)

RNG = np.random.default_rng(19)


def bits(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


def scalar_matmul(A, B):
    out = [[0.0] * len(B[0]) for _ in A]
    for i, row in enumerate(A):
        for j in range(len(B[0])):
            s = 0.0
            for k, a in enumerate(row):
                s += float(a) * float(B[k][j])
            out[i][j] = s
    return np.array(out)


def scalar_cholesky_solve(G, b):
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for j in range(n):
        s = float(G[j][j])
        for i in range(j):
            s -= L[j][i] * L[j][i]
        L[j][j] = math.sqrt(s)
        for r in range(j + 1, n):
            s = float(G[r][j])
            for i in range(j):
                s -= L[r][i] * L[j][i]
            L[r][j] = s / L[j][j]
    y = [0.0] * n
    for r in range(n):
        s = float(b[r])
        for i in range(r):
            s -= L[r][i] * y[i]
        y[r] = s / L[r][r]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = y[r]
        for i in range(n - 1, r, -1):
            s -= L[i][r] * x[i]
        x[r] = s / L[r][r]
    return np.array(x)


@pytest.mark.parametrize("shape", [(1, 1, 1), (3, 4, 2), (12, 6, 7), (40, 28, 28)])
def test_matmul_and_matvec_are_numpy_to_rounding_and_the_stated_order_exactly(shape):
    n, k, m = shape
    A, B, x = RNG.normal(size=(n, k)), RNG.normal(size=(k, m)), RNG.normal(size=k)
    np.testing.assert_allclose(fixed_order.matmul(A, B), A @ B, rtol=1e-12, atol=1e-13)
    assert np.array_equal(bits(fixed_order.matmul(A, B)), bits(scalar_matmul(A, B)))
    assert np.array_equal(bits(fixed_order.matvec(A, x)),
                          bits(scalar_matmul(A, x[:, None])[:, 0]))


@pytest.mark.parametrize("n", [1, 2, 6, 28])
def test_cholesky_solve_is_lapack_to_rounding_and_the_stated_order_exactly(n):
    X = RNG.normal(size=(n, n))
    G, b = X @ X.T + n * np.eye(n), RNG.normal(size=n)
    x = fixed_order.cholesky_solve(G, b)
    np.testing.assert_allclose(x, np.linalg.solve(G, b), rtol=1e-11, atol=1e-13)
    assert np.array_equal(bits(x), bits(scalar_cholesky_solve(G, b)))


def test_cholesky_refuses_an_indefinite_matrix_and_passes_a_non_finite_one_on():
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        fixed_order.cholesky_solve(np.array([[1.0, 2.0], [2.0, 1.0]]), np.ones(2))
    assert not np.isfinite(fixed_order.cholesky_solve(np.array([[np.nan, 0.0], [0.0, 1.0]]),
                                                      np.ones(2))).all()


@pytest.mark.parametrize("n", [1, 3, 16])
def test_solve_is_lapack_to_rounding_for_vectors_and_matrices(n):
    A = RNG.normal(size=(n, n)) + 2 * np.eye(n)
    b, B = RNG.normal(size=n), RNG.normal(size=(n, 3))
    np.testing.assert_allclose(fixed_order.solve(A, b), np.linalg.solve(A, b), rtol=1e-10)
    np.testing.assert_allclose(fixed_order.solve(A, B), np.linalg.solve(A, B), rtol=1e-10)
    with pytest.raises(np.linalg.LinAlgError):
        fixed_order.solve(np.zeros((n, n)), b)


def test_tridiagonal_solve_is_the_dense_solution():
    n = 30
    lower, upper = RNG.uniform(0, 1, n), RNG.uniform(0, 1, n)
    diagonal = lower + upper + RNG.uniform(0.5, 2, n)
    dense = np.diag(diagonal) + np.diag(lower[1:], -1) + np.diag(upper[:-1], 1)
    b = RNG.normal(size=(n, 3))
    np.testing.assert_allclose(fixed_order.tridiagonal_solve(lower, diagonal, upper, b),
                               np.linalg.solve(dense, b), rtol=1e-11, atol=1e-13)


def test_norm1_is_numpys():
    A = RNG.normal(size=(5, 4))
    assert fixed_order.norm1(A) == pytest.approx(np.linalg.norm(A, 1), rel=1e-15)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_symmetric_eigen_is_lapacks_with_its_sign_rule(n):
    X = RNG.normal(size=(n, n))
    S = X @ X.T
    values, vectors = fixed_order.symmetric_eigen(S)
    expected_values, expected_vectors = np.linalg.eigh(S)
    np.testing.assert_allclose(values, expected_values, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(vectors @ np.diag(values) @ vectors.T, S, atol=1e-12)
    np.testing.assert_allclose(vectors.T @ vectors, np.eye(n), atol=1e-13)
    for k in range(n):
        column = vectors[:, k]
        assert column[np.argmax(np.abs(column))] > 0
        # the same direction as LAPACK's, up to its sign
        assert abs(abs(column @ expected_vectors[:, k]) - 1.0) < 1e-12


def test_symmetric_eigen_of_a_singular_and_a_diagonal_matrix():
    values, vectors = fixed_order.symmetric_eigen(np.zeros((2, 2)))
    assert values.tolist() == [0.0, 0.0] and vectors.tolist() == [[1.0, 0.0], [0.0, 1.0]]
    values, vectors = fixed_order.symmetric_eigen(np.diag([3.0, -1.0]))
    assert values.tolist() == [-1.0, 3.0] and vectors.tolist() == [[0.0, 1.0], [1.0, 0.0]]


@pytest.mark.parametrize("model,N2,Nu", [("height", 3, 3), ("height", 14, 14), ("xy", 3, 3),
                                          ("xy", 14, 14), ("xy", 10, 4)])
def test_the_horizon_problem_gives_the_receding_horizon_moves(model, N2, Nu):
    """b² M + R and b F x̃ (M, F formed once) against (P, H) formed at each sample and
    eq. 26/27 solved by LAPACK: the same moves to rounding, unconstrained and bounded."""
    T, m = 0.2, 0.74
    if model == "height":
        B0, q, r = [[0.0], [1.0]], (1.0, 1.0), [0.01]
    else:
        B0, q, r = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], (5.0, 1.0, 5.0, 1.0), \
            (90.0, 90.0)
    Q, R = stacked_weights(q, r, N2, Nu)
    for _ in range(10):
        if model == "height":
            phi, theta = RNG.uniform(-0.5, 0.5, 2)
            A, B = height_error_model(T, m, phi, theta)
            x0 = RNG.normal(size=2)
        else:
            A, B = xy_error_model(T, m, RNG.uniform(3, 12))
            x0 = RNG.normal(size=4)
        b = B[1, 0]
        problem = HorizonProblem(A, B0, q, r, N2, Nu)
        P, H = prediction_matrices(A, B, N2, Nu)
        np.testing.assert_allclose(problem.moves(b, x0), receding_horizon_moves(P, H, Q, R, x0),
                                   rtol=1e-9, atol=1e-12)
        lower, upper = -0.05 * np.ones(H.shape[1]), 0.05 * np.ones(H.shape[1])
        np.testing.assert_allclose(problem.bounded_moves(b, x0, lower, upper),
                                   constrained_moves(P, H, Q, R, x0, lower, upper),
                                   rtol=1e-8, atol=1e-10)
