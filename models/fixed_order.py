"""Small dense linear algebra in one fixed order of operations, without BLAS or LAPACK.

Everything the simulation computes — at construction (prediction matrices, matrix
exponentials, covariance factors, spline coefficients) as well as at every sample — goes
through these functions instead of numpy's ``@``, ``np.dot`` or ``np.linalg``. Those call
OpenBLAS, whose kernel is chosen per process from the CPU and the environment
(``OPENBLAS_CORETYPE``, ``OPENBLAS_NUM_THREADS``): a Haswell kernel fuses multiply-adds that a
Sandybridge kernel rounds twice, so the same run gave other bits in a host with another
environment (docs/performance.md, "Bits that do not depend on the process").

Here each result element is a sum taken in a stated order, and numpy is used only for
elementwise arithmetic (``+ - * /`` and ``sqrt`` are correctly rounded whatever the SIMD
width), never for a reduction. A C loop written in the order each docstring states gives
the same bits (the models' C kernels are written so).

All functions take and return float64 arrays; the matrices here are small (at most a few
hundred rows), so the Python-level loops cost little.
"""

from __future__ import annotations

import math

import numpy as np


def matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The product A B, element (i, j) summed as ((0 + a_i0 b_0j) + a_i1 b_1j) + … .

    Parameters
    ----------
    A : array of shape (n, k)
    B : array of shape (k, m)

    Returns
    -------
    array of shape (n, m)
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    out = np.zeros((A.shape[0], B.shape[1]))
    for k in range(A.shape[1]):
        out += A[:, k, None] * B[None, k, :]
    return out


def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The product A x, element i summed as ((0 + a_i0 x_0) + a_i1 x_1) + … .

    Parameters
    ----------
    A : array of shape (n, k)
    x : array of shape (k,)

    Returns
    -------
    array of shape (n,)
    """
    A = np.asarray(A, dtype=float)
    out = np.zeros(A.shape[0])
    for k, value in enumerate(np.asarray(x, dtype=float)):
        out += A[:, k] * value
    return out


def norm1(A: np.ndarray) -> float:
    """The matrix 1-norm max_j Σ_i |a_ij|, each column summed from the first row down.

    Parameters
    ----------
    A : array of shape (n, m)

    Returns
    -------
    float
    """
    A = np.asarray(A, dtype=float)
    sums = np.zeros(A.shape[1])
    for row in A:
        sums += np.abs(row)
    return float(sums.max()) if sums.size else 0.0


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b, by Gaussian elimination with partial pivoting (small dense A).

    Column j: the pivot is the first row r ≥ j of largest |a_rj|; rows below are updated as
    a_rc − (a_rj / a_jj) a_jc, b_r − (a_rj / a_jj) b_j. Back substitution takes
    x_r = (b_r − a_r,n−1 x_n−1 − a_r,n−2 x_n−2 − … − a_r,r+1 x_r+1) / a_rr, the terms
    subtracted from the last column inwards.

    Parameters
    ----------
    A : array of shape (n, n)
        Non-singular matrix.
    b : array of shape (n,) or (n, m)
        Right-hand side(s).

    Returns
    -------
    array of the shape of b

    Raises
    ------
    np.linalg.LinAlgError
        A is singular (a zero pivot).
    """
    A = np.array(A, dtype=float)
    x = np.array(b, dtype=float)
    n = A.shape[0]
    for j in range(n):
        pivot = j + int(np.argmax(np.abs(A[j:, j])))
        if A[pivot, j] == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        if pivot != j:
            A[[j, pivot]], x[[j, pivot]] = A[[pivot, j]], x[[pivot, j]]
        factors = A[j + 1:, j] / A[j, j]
        A[j + 1:, j:] -= factors[:, None] * A[j, None, j:]
        x[j + 1:] -= factors.reshape((-1,) + (1,) * (x.ndim - 1)) * x[j]
    for r in range(n - 1, -1, -1):
        x[r] = x[r] / A[r, r]
        x[:r] -= A[:r, r].reshape((-1,) + (1,) * (x.ndim - 1)) * x[r]
    return x


def cholesky_solve(G: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with G x = b for a symmetric positive-definite G, by Cholesky G = L Lᵀ.

    l_jj = √(g_jj − l_j0² − l_j1² − …), l_rj = (g_rj − l_r0 l_j0 − l_r1 l_j1 − …) / l_jj;
    then L y = b with y_r = (b_r − l_r0 y_0 − l_r1 y_1 − …) / l_rr, and Lᵀ x = y with
    x_r = (y_r − l_n−1,r x_n−1 − l_n−2,r x_n−2 − … − l_r+1,r x_r+1) / l_rr: every sum in the
    order written.

    Parameters
    ----------
    G : array of shape (n, n)
        Symmetric positive-definite matrix (only its lower triangle is read).
    b : array of shape (n,)

    Returns
    -------
    array of shape (n,)

    Raises
    ------
    np.linalg.LinAlgError
        G is finite but not positive definite (a pivot ≤ 0). A non-finite G is no error:
        x is then not finite.
    """
    L = np.tril(np.array(G, dtype=float))
    n = L.shape[0]
    for j in range(n):
        pivot = float(L[j, j])
        if pivot <= 0.0 and math.isfinite(pivot):
            raise np.linalg.LinAlgError("matrix is not positive definite")
        # a non-finite G (a diverging loop) gives a non-finite x, as LAPACK would, for the
        # caller's divergence check to report
        L[j, j] = math.sqrt(pivot) if pivot > 0.0 else math.nan
        L[j + 1:, j] /= L[j, j]
        # the trailing block loses l_rj l_cj, the j-th term of each sum above (its upper
        # triangle is updated too, and never read)
        L[j + 1:, j + 1:] -= L[j + 1:, j, None] * L[None, j + 1:, j]
    y = np.array(b, dtype=float)
    for r in range(n):
        y[r] = y[r] / L[r, r]
        y[r + 1:] -= L[r + 1:, r] * y[r]
    for r in range(n - 1, -1, -1):
        y[r] = y[r] / L[r, r]
        y[:r] -= L[r, :r] * y[r]
    return y


def tridiagonal_solve(lower: np.ndarray, diagonal: np.ndarray, upper: np.ndarray,
                      b: np.ndarray) -> np.ndarray:
    """x with T x = b for a diagonally dominant tridiagonal T (Thomas algorithm).

    Forward: w_i = lower_i / d_i−1, d_i ← d_i − w_i upper_i−1, b_i ← b_i − w_i b_i−1;
    backward: x_n−1 = b_n−1 / d_n−1, x_i = (b_i − upper_i x_i+1) / d_i.

    Parameters
    ----------
    lower : array of shape (n,)
        Sub-diagonal, lower[i] = T[i, i−1] (lower[0] is not used).
    diagonal : array of shape (n,)
    upper : array of shape (n,)
        Super-diagonal, upper[i] = T[i, i+1] (upper[n−1] is not used).
    b : array of shape (n,) or (n, m)

    Returns
    -------
    array of the shape of b
    """
    d = np.array(diagonal, dtype=float)
    x = np.array(b, dtype=float)
    n = d.size
    for i in range(1, n):
        w = lower[i] / d[i - 1]
        d[i] = d[i] - w * upper[i - 1]
        x[i] = x[i] - w * x[i - 1]
    x[n - 1] = x[n - 1] / d[n - 1]
    for i in range(n - 2, -1, -1):
        x[i] = (x[i] - upper[i] * x[i + 1]) / d[i]
    return x


def symmetric_eigen(S: np.ndarray, sweeps: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and orthonormal eigenvectors of a small symmetric S.

    The cyclic Jacobi method: sweeps over the pairs (p, q), p < q, in row order, each
    rotation zeroing s_pq (Golub & Van Loan, Matrix Computations, §8.5), until the
    off-diagonal part is below rounding. Each eigenvector's sign is fixed so that its entry
    of largest magnitude (the first of equal ones) is positive: the result does not depend
    on how a library would have chosen it.

    Parameters
    ----------
    S : array of shape (n, n)
        Symmetric matrix (the upper triangle is mirrored from the lower one).
    sweeps : int
        Most sweeps (each pair once per sweep); convergence is quadratic, a 3 × 3 matrix
        needs 3 to 5.

    Returns
    -------
    values : array of shape (n,)
    vectors : array of shape (n, n)
        Column k is the eigenvector of values[k].
    """
    A = np.tril(np.array(S, dtype=float))
    A = A + np.tril(A, -1).T
    n = A.shape[0]
    V = np.eye(n)
    for _ in range(sweeps):
        off = 0.0
        for p in range(n):
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        scale = 0.0
        for p in range(n):
            scale += A[p, p] * A[p, p]
        if off <= 1e-36 * scale or off == 0.0:
            break
        for p in range(n):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                # A ← Jᵀ A J and V ← V J with the rotation J in the (p, q) plane
                colp, colq = A[:, p].copy(), A[:, q].copy()
                A[:, p], A[:, q] = c * colp - s * colq, s * colp + c * colq
                rowp, rowq = A[p, :].copy(), A[q, :].copy()
                A[p, :], A[q, :] = c * rowp - s * rowq, s * rowp + c * rowq
                A[p, q] = A[q, p] = 0.0
                vp, vq = V[:, p].copy(), V[:, q].copy()
                V[:, p], V[:, q] = c * vp - s * vq, s * vp + c * vq
    values = np.diag(A).copy()
    order = np.argsort(values, kind="stable")
    values, V = values[order], V[:, order]
    for k in range(n):
        if V[int(np.argmax(np.abs(V[:, k]))), k] < 0.0:
            V[:, k] = -V[:, k]
    return values, V
