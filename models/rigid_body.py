"""Rotational rigid-body terms of the Lagrange–Euler model (paper eqs. 1, 4, 10, 16).

The generalised coordinates are the Z-Y-X Euler angles η = (φ, θ, ψ). The body rates are
ω = W(η) η̇ with

    W(η) = [[1,   0,     -sθ  ],
            [0,   cφ,  sφ cθ ],
            [0,  -sφ,  cφ cθ ]]

(the inverse of the matrix printed in eq. 4). The inertia matrix of eq. 10 is
M(η) = Wᵀ J W with J = diag(Ixx, Iyy, Izz) and C(η, η̇) is built from the Christoffel
symbols of the first kind of M, so that Ṁ − 2C is skew-symmetric (the property the H∞
design of Ortega et al. relies on).

Everything here is plain-float arithmetic on purpose: the plant evaluates these terms four
times per 1 ms step, and for 3×3 matrices scalar Python is several times faster than numpy.
"""

from __future__ import annotations

from math import cos, sin

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
Vector3 = tuple[float, float, float]


def euler_rate_matrix(phi: float, theta: float) -> Matrix3:
    """W(η) with ω = W(η) η̇ (body rates from Euler-angle rates), dimensionless.

    The inverse of the matrix of eq. 4; it does not depend on the yaw angle.

    Parameters
    ----------
    phi, theta : float
        Roll angle φ and pitch angle θ (rad).

    Returns
    -------
    tuple of 3 rows of 3 floats
        W(η), rows as in the module docstring.
    """
    sp, cp, st, ct = sin(phi), cos(phi), sin(theta), cos(theta)
    return ((1.0, 0.0, -st), (0.0, cp, sp * ct), (0.0, -sp, cp * ct))


def inertia_matrix(phi: float, theta: float, Ixx: float, Iyy: float, Izz: float) -> Matrix3:
    """M(η) = Wᵀ J W of eq. 10 (kg·m²); depends on roll and pitch only.

    Parameters
    ----------
    phi, theta : float
        Roll angle φ and pitch angle θ (rad).
    Ixx, Iyy, Izz : float
        Principal moments of inertia about the body axes, the diagonal of J (kg·m²).

    Returns
    -------
    tuple of 3 rows of 3 floats
        The symmetric inertia matrix M(η) of eq. 16 (kg·m²), positive definite for
        |θ| < π/2.
    """
    sp, cp, st, ct = sin(phi), cos(phi), sin(theta), cos(theta)
    m13 = -Ixx * st
    m22 = Iyy * cp * cp + Izz * sp * sp
    m23 = (Iyy - Izz) * sp * cp * ct
    m33 = Ixx * st * st + (Iyy * sp * sp + Izz * cp * cp) * ct * ct
    return ((Ixx, 0.0, m13), (0.0, m22, m23), (m13, m23, m33))


def coriolis_matrix(phi: float, theta: float, dphi: float, dtheta: float, dpsi: float,
                    Ixx: float, Iyy: float, Izz: float) -> Matrix3:
    """C(η, η̇) of eq. 16 from the Christoffel symbols of M (kg·m²/s).

    Parameters
    ----------
    phi, theta : float
        Roll angle φ and pitch angle θ (rad); C does not depend on the yaw angle.
    dphi, dtheta, dpsi : float
        Euler-angle rates φ̇, θ̇, ψ̇ (rad/s).
    Ixx, Iyy, Izz : float
        Principal moments of inertia about the body axes, the diagonal of J (kg·m²).

    Returns
    -------
    tuple of 3 rows of 3 floats
        C(η, η̇) (kg·m²/s), so that C η̇ is the Coriolis and centrifugal moment (N·m) and
        Ṁ − 2C is skew-symmetric.
    """
    sp, cp, st, ct = sin(phi), cos(phi), sin(theta), cos(theta)
    d = Iyy - Izz
    scp = sp * cp
    c2p = cp * cp - sp * sp
    b = Ixx + d * c2p          # Ixx + (Iyy - Izz) cos 2φ
    b_ = Ixx - d * c2p         # Ixx - (Iyy - Izz) cos 2φ
    a = Iyy * sp * sp + Izz * cp * cp - Ixx
    ctst = ct * st
    ct2 = ct * ct
    c12 = -0.5 * b * ct * dpsi + d * scp * dtheta
    c13 = -0.5 * b * ct * dtheta - d * scp * ct2 * dpsi
    c21 = -c12
    c22 = -d * scp * dphi
    c23 = 0.5 * b * ct * dphi + a * ctst * dpsi
    c31 = -0.5 * b_ * ct * dtheta + d * scp * ct2 * dpsi
    c32 = -0.5 * b_ * ct * dphi - d * scp * st * dtheta - a * ctst * dpsi
    c33 = d * scp * ct2 * dphi - a * ctst * dtheta
    return ((0.0, c12, c13), (c21, c22, c23), (c31, c32, c33))


def mat_vec(A: Matrix3, v: Vector3) -> Vector3:
    """A v for a 3×3 matrix given as nested tuples.

    Parameters
    ----------
    A : tuple of 3 rows of 3 floats
        The matrix, row by row (any unit).
    v : 3 floats
        The vector (any unit).

    Returns
    -------
    tuple of 3 floats
        The product A v, in the product of the two units.
    """
    return (A[0][0] * v[0] + A[0][1] * v[1] + A[0][2] * v[2],
            A[1][0] * v[0] + A[1][1] * v[1] + A[1][2] * v[2],
            A[2][0] * v[0] + A[2][1] * v[1] + A[2][2] * v[2])


def solve_symmetric3(A: Matrix3, b: Vector3) -> Vector3:
    """Solve A x = b for a symmetric, positive-definite 3×3 A by the adjugate (Cramer's rule).

    M(η) has condition number ~1/cos²θ; at the attitudes a quadrotor flies (|θ| well below
    π/2) this is exact to rounding.

    Parameters
    ----------
    A : tuple of 3 rows of 3 floats
        The symmetric matrix, row by row (only its upper triangle is read), e.g. M(η) in
        kg·m².
    b : 3 floats
        The right-hand side, e.g. τ_η − C(η, η̇) η̇ in N·m (eq. 17).

    Returns
    -------
    tuple of 3 floats
        x = A⁻¹ b, in the unit of b over that of A (rad/s² for the example: η̈ of eq. 17).
    """
    a11, a12, a13 = A[0]
    a22, a23 = A[1][1], A[1][2]
    a33 = A[2][2]
    k11 = a22 * a33 - a23 * a23
    k12 = a13 * a23 - a12 * a33
    k13 = a12 * a23 - a13 * a22
    k22 = a11 * a33 - a13 * a13
    k23 = a12 * a13 - a11 * a23
    k33 = a11 * a22 - a12 * a12
    det = a11 * k11 + a12 * k12 + a13 * k13
    b1, b2, b3 = b
    return ((k11 * b1 + k12 * b2 + k13 * b3) / det,
            (k12 * b1 + k22 * b2 + k23 * b3) / det,
            (k13 * b1 + k23 * b2 + k33 * b3) / det)


def rotation_matrix(phi: float, theta: float, psi: float) -> Matrix3:
    """R_I of eq. 1: body-to-inertial rotation for Z-Y-X Euler angles.

    Parameters
    ----------
    phi, theta, psi : float
        Roll angle φ, pitch angle θ and yaw angle ψ (rad).

    Returns
    -------
    tuple of 3 rows of 3 floats
        The orthonormal matrix R_I (dimensionless) that maps body-frame components to
        inertial ones, v = R_I V (eq. 2).
    """
    sp, cp, st, ct, ss, cs = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
    return ((cs * ct, cs * st * sp - ss * cp, cs * st * cp + ss * sp),
            (ss * ct, ss * st * sp + cs * cp, ss * st * cp - cs * sp),
            (-st, ct * sp, ct * cp))
