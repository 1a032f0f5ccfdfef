"""Exact discretisation of linear time-invariant models with numpy alone (the FMUs carry no
scipy): the matrix exponential, and the covariance of white noise integrated over a step.
Their products and solves go through :mod:`.fixed_order`, so that the filters built from them
have the same bits in every process, whatever BLAS kernel it picked.

A continuous model ẋ = A x + G η driven by white noise η of intensity q (E[η(t) η(s)ᵀ] =
q I δ(t − s)) sampled every h seconds is exactly x(k+1) = Φ x(k) + w(k), with Φ = e^{Ah} and
w(k) zero-mean Gaussian, independent between steps, of covariance
Q_d = q ∫₀ʰ e^{Aτ} G Gᵀ e^{Aᵀτ} dτ (Van Loan, "Computing integrals involving the matrix
exponential", IEEE TAC 23(3), 1978). Its stationary covariance P∞ solves the Lyapunov
equation A P + P Aᵀ + q G Gᵀ = 0.
"""

from __future__ import annotations

import math

import numpy as np

from .fixed_order import matmul, norm1, solve


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices only).

    For the matrices of this package (3×3 filters, 4×4 Van Loan blocks) this is accurate to
    rounding (tested against scipy.linalg.expm).

    Parameters
    ----------
    A : array of shape (n, n)
        Square matrix (dimensionless: the caller has multiplied a system matrix by a time).

    Returns
    -------
    array of shape (n, n)
        e^A: A is scaled by 2^-s until its 1-norm is at most 0.25, the Taylor series is
        summed to degree 19, and the result squared s times.
    """
    norm = norm1(A)
    squarings = max(0, int(math.ceil(math.log2(norm / 0.25)))) if norm > 0.25 else 0
    S = A / 2.0**squarings
    result, term = np.eye(A.shape[0]), np.eye(A.shape[0])
    for k in range(1, 20):
        term = matmul(term, S) / k
        result = result + term
    for _ in range(squarings):
        result = matmul(result, result)
    return result


def discrete_noise(A: np.ndarray, G: np.ndarray, intensity: float,
                   h: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Q_d) of ẋ = A x + G η over a step h (s), η white of the given intensity.

    Van Loan: with F = [[−A, q G Gᵀ], [0, Aᵀ]] h and e^F = [[·, F12], [0, F22]],
    Φ = F22ᵀ and Q_d = Φ F12.

    Parameters
    ----------
    A : array of shape (n, n)
        System matrix of the continuous model (1/s).
    G : array of shape (n, m)
        Noise input matrix (state units per unit of η).
    intensity : float
        Intensity q of the white noise η, E[η(t) η(s)ᵀ] = q I δ(t − s) (units of η² · s).
    h : float
        Sampling step (s).

    Returns
    -------
    phi : array of shape (n, n)
        Transition matrix Φ = e^{Ah}.
    Q : array of shape (n, n)
        Covariance Q_d of the noise w(k) added over one step (state units squared),
        symmetrised against rounding.
    """
    n = A.shape[0]
    F = np.zeros((2 * n, 2 * n))
    F[:n, :n] = -A
    F[:n, n:] = intensity * matmul(G, G.T)
    F[n:, n:] = A.T
    E = expm(F * h)
    phi = E[n:, n:].T
    Q = matmul(phi, E[:n, n:])
    return phi, 0.5 * (Q + Q.T)


def stationary_covariance(A: np.ndarray, G: np.ndarray, intensity: float) -> np.ndarray:
    """P∞ with A P + P Aᵀ + q G Gᵀ = 0 (A stable), by solving the vectorised equation.

    Parameters
    ----------
    A : array of shape (n, n)
        Stable system matrix of the continuous model (1/s).
    G : array of shape (n, m)
        Noise input matrix (state units per unit of η).
    intensity : float
        Intensity q of the white noise η (units of η² · s).

    Returns
    -------
    array of shape (n, n)
        The stationary state covariance P∞ (state units squared), symmetrised.
    """
    n = A.shape[0]
    eye = np.eye(n)
    lhs = np.kron(eye, A) + np.kron(A, eye)
    P = solve(lhs, -(intensity * matmul(G, G.T)).reshape(-1)).reshape(n, n)
    return 0.5 * (P + P.T)
