"""Error-model state-space predictive controller, E-SSPC (paper §3, eqs. 18–27).

Two unconstrained receding-horizon controllers act on the error between the vehicle and a
*virtual reference vehicle* that flies the reference trajectory exactly:

* height: error x̃_z = (z − z_d, w0 − ż_d), input Ũ1 = U1 − U1_ref (eq. 22, with the
  Euler-discretisation A = [[1, T], [0, 1]]; the paper prints [[1, 1], [0, T]], a typo);
* x–y: error x̃_xy = (x − x_d, u0 − ẋ_d, y − y_d, v0 − ẏ_d), virtual inputs
  ũ = (u_x − u_x,ref, u_y − u_y,ref), with U1 as a time-varying parameter (eq. 23).

The virtual vehicle's inputs come from eq. 18 with the reference accelerations and the
current angles as parameters: U1_ref = m (g + z̈_d) / (cθ cφ), u_ref = m (ẍ_d, ÿ_d) / U1.
The error is driven to zero: the error references x̃_r and Ũ_r of eqs. 24–27 are zero
(see docs/paper-notes.md for why the printed definitions are not used).
Roll and pitch references follow from (u_x, u_y) and the current ψ by inverting eq. 19.

The enhanced tracking mode (docs/tracking.md; off in the paper) adds two options: the
horizontal feed-forward taken ``feedforward_lead`` seconds ahead, to cancel the attitude
loop's reference-filter delay, and a :class:`DisturbanceObserver` whose estimate of the
unmeasured acceleration the virtual vehicle cancels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fixed_order import cholesky_solve, matmul, matvec
from .parameters import ESSPCParameters, ParameterError
from .trajectories import Trajectory


def height_error_model(T: float, m: float, phi: float, theta: float) -> tuple[np.ndarray, ...]:
    """(A, B) of the height error model, eq. 22 corrected; T in s, m in kg, angles in rad.

    Parameters
    ----------
    T : float
        Sample time of the E-SSPC (s).
    m : float
        Nominal mass of the controller's model (kg).
    phi, theta : float
        Current roll and pitch angles (rad), parameters of the time-varying input matrix.

    Returns
    -------
    A : array of shape (2, 2)
        [[1, T], [0, 1]], acting on the error (z̃ in m, w̃0 in m/s).
    B : array of shape (2, 1)
        [[0], [T cθ cφ / m]] (m/s per N), acting on the thrust error Ũ1 (N).
    """
    A = np.array([[1.0, T], [0.0, 1.0]])
    B = np.array([[0.0], [height_input_gain(T, m, phi, theta)]])
    return A, B


def height_input_gain(T: float, m: float, phi: float, theta: float) -> float:
    """b = T cθ cφ / m (m/s per N): eq. 22's input matrix is b (0, 1)ᵀ.

    Parameters
    ----------
    T : float
        Sample time (s).
    m : float
        Nominal mass (kg).
    phi, theta : float
        Current roll and pitch (rad).
    """
    return T / m * math.cos(theta) * math.cos(phi)


def xy_input_gain(T: float, m: float, U1: float) -> float:
    """b = T U1 / m (m/s): eq. 23's input matrix is b times a fixed pattern of ones.

    Parameters
    ----------
    T : float
        Sample time (s).
    m : float
        Nominal mass (kg).
    U1 : float
        Current thrust (N).
    """
    return T / m * U1


def xy_error_model(T: float, m: float, U1: float) -> tuple[np.ndarray, ...]:
    """(A, B) of the x–y error model, eq. 23; U1 in N is the time-varying parameter.

    Parameters
    ----------
    T : float
        Sample time of the E-SSPC (s).
    m : float
        Nominal mass of the controller's model (kg).
    U1 : float
        Current thrust (N).

    Returns
    -------
    A : array of shape (4, 4)
        Two Euler-discretised double integrators on the error (x̃, ũ0, ỹ, ṽ0) (m, m/s).
    B : array of shape (4, 2)
        T U1 / m (m/s) in the velocity rows, acting on the virtual-input errors (ũx, ũy)
        (dimensionless).
    """
    A = np.array([[1.0, T, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0],
                  [0.0, 0.0, 1.0, T], [0.0, 0.0, 0.0, 1.0]])
    b = xy_input_gain(T, m, U1)
    B = np.array([[0.0, 0.0], [b, 0.0], [0.0, 0.0], [0.0, b]])
    return A, B


def prediction_matrices(A: np.ndarray, B: np.ndarray, N2: int,
                        Nu: int) -> tuple[np.ndarray, np.ndarray]:
    """Stacked predictions X = P x̃(k) + H Ũ of eq. 25.

    X stacks x̃(k+1) … x̃(k+N2); Ũ stacks ũ(k) … ũ(k+Nu−1) and the input is held at
    ũ(k+Nu−1) after the control horizon. B is frozen at its value at k. The products are
    :func:`.fixed_order.matmul`'s, and the blocks of a held input are added in the order of
    i: the same bits in every process.

    Parameters
    ----------
    A : array of shape (n, n)
        Transition matrix of the error model (eq. 22 or 23).
    B : array of shape (n, p)
        Input matrix of the error model at sample k.
    N2 : int
        Prediction horizon (samples).
    Nu : int
        Control horizon (samples), 1 ≤ Nu ≤ N2.

    Returns
    -------
    P : array of shape (N2·n, n)
    H : array of shape (N2·n, Nu·p)
    """
    n, p = B.shape
    P = np.zeros((N2 * n, n))
    H = np.zeros((N2 * n, Nu * p))
    powers = [np.eye(n)]
    for _ in range(N2):
        powers.append(matmul(A, powers[-1]))
    for j in range(1, N2 + 1):
        P[(j - 1) * n:j * n] = powers[j]
        for i in range(j):  # input applied at k+i reaches x̃(k+j) through A^(j-1-i)
            column = min(i, Nu - 1)
            H[(j - 1) * n:j * n, column * p:(column + 1) * p] += matmul(powers[j - 1 - i], B)
    return P, H


def receding_horizon_moves(P: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray,
                           x0: np.ndarray, x_ref: np.ndarray | None = None,
                           u_ref: np.ndarray | None = None) -> np.ndarray:
    """Minimiser Ũ of eq. 24, (X − X_r)ᵀQ(X − X_r) + (Ũ − Ũ_r)ᵀR(Ũ − Ũ_r) — eq. 26/27.

    Parameters
    ----------
    P, H : arrays
        Prediction matrices from :func:`prediction_matrices`.
    Q, R : arrays
        Block-diagonal stacked weights, shapes (N2·n, N2·n) and (Nu·p, Nu·p).
    x0 : array of shape (n,)
        Current error x̃(k).
    x_ref, u_ref : arrays, optional
        Stacked error and input references (zero if omitted).

    Returns
    -------
    array of shape (Nu·p,)
        The optimal sequence; only its first p entries are applied.
    """
    x_ref = np.zeros(P.shape[0]) if x_ref is None else x_ref
    u_ref = np.zeros(H.shape[1]) if u_ref is None else u_ref
    HtQ = H.T @ Q
    return np.linalg.solve(HtQ @ H + R, HtQ @ (x_ref - P @ x0) + R @ u_ref)


def constrained_moves(P: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray,
                      x0: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Minimiser of eq. 24 (zero error targets) subject to lower ≤ Ũ ≤ upper, by DAQP.

    The cost X̃ᵀQX̃ + ŨᵀRŨ with X̃ = P x̃(k) + HŨ is the QP ½ŨᵀGŨ + fᵀŨ with G = HᵀQH + R and
    f = HᵀQP x̃(k) (both halved). DAQP (a dual active-set solver) is imported only here, so the
    unconstrained default — and the FMUs using it — need numpy alone.

    Parameters
    ----------
    P, H : arrays
        Prediction matrices from :func:`prediction_matrices`.
    Q, R : arrays
        Block-diagonal stacked weights, shapes (N2·n, N2·n) and (Nu·p, Nu·p).
    x0 : array of shape (n,)
        Current error x̃(k).
    lower, upper : arrays of shape (Nu·p,)
        Bounds of the stacked input errors Ũ (the input bounds minus the virtual vehicle's
        input, in the units of the input: N for the thrust, dimensionless for u_x, u_y).

    Returns
    -------
    array of shape (Nu·p,)
        The optimal constrained sequence; only its first p entries are applied.

    Raises
    ------
    ParameterError
        DAQP is not installed.
    FloatingPointError
        DAQP reports no solution (exit flag < 1).
    """
    HtQ = H.T @ Q
    return bounded_qp(HtQ @ H + R, HtQ @ (P @ x0), lower, upper)


def bounded_qp(G: np.ndarray, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """argmin ½ŨᵀGŨ + fᵀŨ subject to lower ≤ Ũ ≤ upper, by DAQP (dual active set, in C).

    DAQP is imported only here, so the unconstrained default — and the FMUs using it — need
    numpy alone. DAQP itself uses no BLAS.

    Parameters
    ----------
    G : array of shape (k, k)
        Symmetric positive-definite Hessian.
    f : array of shape (k,)
        Linear term.
    lower, upper : arrays of shape (k,)
        Bounds of Ũ.

    Returns
    -------
    array of shape (k,)

    Raises
    ------
    ParameterError
        DAQP is not installed.
    FloatingPointError
        DAQP reports no solution (exit flag < 1).
    """
    try:
        import daqp
    except ImportError:  # pragma: no cover - depends on the environment
        raise ParameterError("parameter 'constrained' needs the DAQP package: "
                             "pip install daqp") from None
    x, _, exitflag, _ = daqp.solve(np.ascontiguousarray(G, dtype=float),
                                   np.ascontiguousarray(f, dtype=float),
                                   np.zeros((0, G.shape[0])),
                                   np.ascontiguousarray(upper, dtype=float),
                                   np.ascontiguousarray(lower, dtype=float))
    if exitflag < 1:
        raise FloatingPointError(f"the constrained E-SSPC QP failed (DAQP exit flag {exitflag})")
    return np.asarray(x)


class HorizonProblem:
    """The receding-horizon problem of one error model, solved at every sample (eqs. 24–27).

    Both error models have a constant A and an input matrix B = b B₀ whose scale b alone
    varies with the operating point (eq. 22: b = T cθ cφ / m; eq. 23: b = T U1 / m). So
    H = b H₀ and, with the stacked diagonal weights q and r,

        G = b² M + diag(r),   f = b F x̃(k),   M = H₀ᵀ diag(q) H₀,   F = H₀ᵀ diag(q) P,

    M and F formed once. Every product and the solve are :mod:`.fixed_order`'s: the moves
    have the same bits in every process (no BLAS kernel chooses their rounding). They equal
    :func:`receding_horizon_moves` / :func:`constrained_moves` on (P, b H₀) to rounding.

    Parameters
    ----------
    A : array of shape (n, n)
        Transition matrix of the error model.
    B0 : array of shape (n, p)
        Input matrix for b = 1.
    q_diag : sequence of n floats
        Diagonal of the weight of one predicted error (Qz or Qxy).
    r_diag : sequence of p floats
        Diagonal of the weight of one input error (Rz or Rxy), > 0.
    N2, Nu : int
        Prediction and control horizons (samples).
    """

    def __init__(self, A, B0, q_diag, r_diag, N2: int, Nu: int):
        P, H0 = prediction_matrices(np.asarray(A, dtype=float), np.asarray(B0, dtype=float),
                                    N2, Nu)
        q = np.tile(np.asarray(q_diag, dtype=float), N2)
        self.r = np.tile(np.asarray(r_diag, dtype=float), Nu)
        H0tQ = H0.T * q  # (H₀ᵀ diag(q))_ij = h_ji q_j: one rounding, as a C loop writes it
        self.M = matmul(H0tQ, H0)
        self.F = matmul(H0tQ, P)
        self._diagonal = np.diag_indices(self.r.size)

    def normal_equations(self, b: float, x0) -> tuple[np.ndarray, np.ndarray]:
        """(G, f) of the QP ½ŨᵀGŨ + fᵀŨ at input scale b for the error x̃(k).

        Parameters
        ----------
        b : float
            Scale of the input matrix at this sample (see the class).
        x0 : sequence of n floats
            Current error x̃(k).

        Returns
        -------
        G : array of shape (Nu·p, Nu·p)
        f : array of shape (Nu·p,)
        """
        G = (b * b) * self.M
        G[self._diagonal] += self.r
        return G, b * matvec(self.F, x0)

    def moves(self, b: float, x0) -> np.ndarray:
        """The unconstrained minimiser Ũ = −G⁻¹ f (eq. 26/27 with zero error references).

        Parameters
        ----------
        b : float
            Scale of the input matrix at this sample.
        x0 : sequence of n floats
            Current error x̃(k).

        Returns
        -------
        array of shape (Nu·p,)
            Only its first p entries are applied.
        """
        G, f = self.normal_equations(b, x0)
        return cholesky_solve(G, -f)

    def bounded_moves(self, b: float, x0, lower, upper) -> np.ndarray:
        """The minimiser subject to lower ≤ Ũ ≤ upper (:func:`bounded_qp`).

        Parameters
        ----------
        b : float
            Scale of the input matrix at this sample.
        x0 : sequence of n floats
            Current error x̃(k).
        lower, upper : arrays of shape (Nu·p,)
            Bounds of the stacked input errors.

        Returns
        -------
        array of shape (Nu·p,)
        """
        G, f = self.normal_equations(b, x0)
        return bounded_qp(G, f, lower, upper)


def stacked_weights(q_diag, r_diag, N2: int, Nu: int) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal Q = I_N2 ⊗ diag(q), R = I_Nu ⊗ diag(r): the weights of eq. 24.

    Parameters
    ----------
    q_diag : float or sequence of floats
        Diagonal of the weight on one predicted error x̃(k+j) (Qz or Qxy).
    r_diag : float or sequence of floats
        Diagonal of the weight on one input error ũ(k+j) (Rz or Rxy).
    N2, Nu : int
        Prediction and control horizons (samples).

    Returns
    -------
    Q : array of shape (N2·n, N2·n)
    R : array of shape (Nu·p, Nu·p)
    """
    return (np.kron(np.eye(N2), np.diag(np.atleast_1d(np.asarray(q_diag, dtype=float)))),
            np.kron(np.eye(Nu), np.diag(np.atleast_1d(np.asarray(r_diag, dtype=float)))))


def first_move_gain(P: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray,
                    inputs: int) -> np.ndarray:
    """State-feedback gain K with ũ(k) = −K x̃(k) equivalent to the unconstrained law.

    The first ``inputs`` rows of (HᵀQH + R)⁻¹ HᵀQP: eq. 26/27 with zero references, of which
    only the first move is applied.

    Parameters
    ----------
    P, H : arrays
        Prediction matrices from :func:`prediction_matrices`.
    Q, R : arrays
        Block-diagonal stacked weights from :func:`stacked_weights`.
    inputs : int
        Number p of inputs of the error model (1 for the height loop, 2 for x–y).

    Returns
    -------
    array of shape (p, n)
        K, in input units per error unit.
    """
    HtQ = H.T @ Q
    return np.linalg.solve(HtQ @ H + R, HtQ @ P)[:inputs]


def tilt_from_virtual_inputs(ux: float, uy: float, psi: float,
                             max_tilt: float) -> tuple[float, float]:
    """Invert eq. 19: (φ_ref, θ_ref) in rad from the virtual inputs and the current ψ.

    u_x = cψ sθ cφ + sψ sφ and u_y = sψ sθ cφ − cψ sφ give sφ = sψ u_x − cψ u_y and
    sθ cφ = cψ u_x + sψ u_y. Both angles are limited to ±max_tilt.

    Parameters
    ----------
    ux, uy : float
        Virtual inputs u_x, u_y of eq. 19 (dimensionless).
    psi : float
        Current yaw angle ψ (rad).
    max_tilt : float
        Bound of both angles (rad), in (0, π/2); the sines are clipped to ±sin(max_tilt).

    Returns
    -------
    phi_ref, theta_ref : float
        Roll and pitch references (rad).
    """
    sphi = math.sin(psi) * ux - math.cos(psi) * uy
    smax = math.sin(max_tilt)
    phi = math.asin(min(max(sphi, -smax), smax))
    stheta = (math.cos(psi) * ux + math.sin(psi) * uy) / math.cos(phi)
    theta = math.asin(min(max(stheta, -smax), smax))
    return phi, theta


@dataclass(frozen=True)
class ESSPCOutput:
    """One sample of the E-SSPC.

    Attributes
    ----------
    U1 : float
        Thrust command (N).
    phi_ref, theta_ref, psi_ref : float
        Attitude references for the H∞ loop (rad).
    x_ref, y_ref, z_ref : float
        Position of the virtual reference vehicle (m).
    U1_ref, ux_ref, uy_ref : float
        Reference inputs of the virtual vehicle (N, -, -).
    ux, uy : float
        Applied virtual inputs (dimensionless).
    """

    U1: float
    phi_ref: float
    theta_ref: float
    psi_ref: float
    x_ref: float
    y_ref: float
    z_ref: float
    U1_ref: float
    ux_ref: float
    uy_ref: float
    ux: float
    uy: float


def thrust_acceleration(U1: float, m: float, phi: float, theta: float,
                        psi: float) -> tuple[float, float, float]:
    """(U1/m) R_I e3 (m/s²): the thrust's part of eq. 15, from the attitude (rad).

    Parameters
    ----------
    U1 : float
        Thrust (N).
    m : float
        Mass (kg).
    phi, theta, psi : float
        Roll, pitch and yaw (rad).

    Returns
    -------
    tuple of 3 floats
        The thrust's acceleration along the inertial x, y, z axes (m/s²), gravity excluded.
    """
    sp, cp, st, ct, ss, cs = (math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                              math.sin(psi), math.cos(psi))
    a = U1 / m
    return (a * (cs * st * cp + ss * sp), a * (ss * st * cp - cs * sp), a * ct * cp)


class DisturbanceObserver:
    """Estimate of the unmeasured acceleration d = A/m of eq. 15 (wind, mass error) (m/s²).

    Between two samples the E-SSPC knows the velocity change it measured and the thrust it
    held; with the attitude measured at both ends, the thrust acceleration is integrated by the
    trapezoidal rule, so

        δ_k = (v_k − v_{k−1})/Δt − ½ (a_T(U1_{k−1}, η_{k−1}) + a_T(U1_{k−1}, η_k)) + g e3,
        d̂_k = d̂_{k−1} + (1 − e^{−Δt/τ}) (δ_k − d̂_{k−1}),

    a first-order low-pass of time constant τ of the raw estimate, exact for a held input.
    The estimate does not depend on the tracking error, so the controller's own transients
    do not wind it up; it absorbs a mass error as well (a_T uses the nominal mass).

    Parameters
    ----------
    m, g : float
        Nominal mass (kg) and gravity (m/s²).
    time_constant : float
        τ (s).
    """

    def __init__(self, m: float, g: float, time_constant: float):
        self.m, self.g, self.time_constant = m, g, time_constant
        self.reset()

    def reset(self) -> None:
        """Forget the history: the estimate d̂ back to zero, no previous sample."""
        self.estimate = (0.0, 0.0, 0.0)
        self.last = None  # (t, velocity, U1, thrust acceleration just after t)

    def update(self, t: float, velocity, eta) -> tuple[float, float, float]:
        """d̂ at sample time t (s) from the measured velocity (m/s) and attitude (rad).

        The first sample, and a sample not later than the previous one, only record the
        velocity; the estimate is updated from the second sample on. :meth:`hold` must
        follow each call, before the next one.

        Parameters
        ----------
        t : float
            Sample time (s).
        velocity : sequence of 3 floats
            Measured velocity (vx, vy, vz) in the inertial frame (m/s).
        eta : sequence of 3 floats
            Measured attitude (φ, θ, ψ) (rad).

        Returns
        -------
        tuple of 3 floats
            The estimate d̂ of the disturbance acceleration in the inertial frame (m/s²).
        """
        if self.last is not None and t > self.last[0]:
            t0, v0, U1, a0 = self.last
            dt = t - t0
            a1 = thrust_acceleration(U1, self.m, *eta)
            gravity = (0.0, 0.0, self.g)
            alpha = 1.0 - math.exp(-dt / self.time_constant)
            self.estimate = tuple(
                self.estimate[i] + alpha * ((velocity[i] - v0[i]) / dt - 0.5 * (a0[i] + a1[i])
                                            + gravity[i] - self.estimate[i]) for i in range(3))
        self.last = (t, tuple(velocity), None, None)
        return self.estimate

    def hold(self, U1: float, eta) -> None:
        """Record the thrust U1 (N) held from the current sample on, at attitude η (rad).

        Parameters
        ----------
        U1 : float
            Thrust commanded at this sample (N).
        eta : sequence of 3 floats
            Attitude (φ, θ, ψ) at this sample (rad), the start of the trapezoid.
        """
        t, velocity = self.last[0], self.last[1]
        self.last = (t, velocity, U1, thrust_acceleration(U1, self.m, *eta))

    def get_state(self):
        """The observer's memory as JSON-ready data: the estimate and the last sample."""
        return {"estimate": list(self.estimate),
                "last": None if self.last is None else [self.last[0], list(self.last[1]),
                                                         self.last[2], list(self.last[3])]}

    def set_state(self, state) -> None:
        """Restore a memory returned by :meth:`get_state`.

        Parameters
        ----------
        state : dict
            ``{"estimate": [3 floats (m/s²)], "last": null or [t (s), velocity (m/s),
            U1 (N), thrust acceleration (m/s²)]}``.
        """
        self.estimate = tuple(state["estimate"])
        last = state["last"]
        self.last = None if last is None else (last[0], tuple(last[1]), last[2],
                                               tuple(last[3]))


class ESSPCController:
    """The E-SSPC of §3 as a sampled-data controller.

    Parameters
    ----------
    params : ESSPCParameters
        Tuning and nominal model (T, horizons, weights, m, g).
    trajectory : Trajectory
        The reference the virtual vehicle flies.

    Notes
    -----
    The paper's law has no memory. With ``disturbance_observer`` the controller keeps the
    :class:`DisturbanceObserver`'s state, exposed by :meth:`get_state` / :meth:`set_state`.
    """

    def __init__(self, params: ESSPCParameters, trajectory: Trajectory):
        self.params = params.validate()
        self.trajectory = trajectory
        p = params
        T = p.sample_time
        self._height = HorizonProblem(height_error_model(T, p.m, 0.0, 0.0)[0], [[0.0], [1.0]],
                                      p.Qz, [p.Rz], p.N2_z, p.Nu_z)
        self._xy = HorizonProblem(xy_error_model(T, p.m, 0.0)[0],
                                  [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
                                  p.Qxy, p.Rxy, p.N2_xy, p.Nu_xy)
        self.observer = (DisturbanceObserver(p.m, p.g, p.observer_time_constant)
                         if p.disturbance_observer else None)

    def get_state(self):
        """The internal state as JSON-ready data (None for the memoryless paper law)."""
        return None if self.observer is None else self.observer.get_state()

    def set_state(self, state) -> None:
        """Restore a state returned by :meth:`get_state` (ignored for the paper law).

        Parameters
        ----------
        state : dict or None
            The disturbance observer's memory (:meth:`DisturbanceObserver.set_state`).
        """
        if self.observer is not None:
            self.observer.set_state(state)

    def compute(self, t: float, state) -> ESSPCOutput:
        """Control at sample time t (s) from the measured 12-state (see models.plant).

        The height loop (eqs. 22, 26) gives U1, the x–y loop (eqs. 23, 27) with that U1 as
        parameter the virtual inputs, and the inversion of eq. 19 the attitude references.

        Parameters
        ----------
        t : float
            Sample time (s).
        state : sequence of at least 9 floats
            The plant state in the order of ``models.parameters.STATE_NAMES``: position
            x, y, z (m), inertial velocity vx, vy, vz (m/s), angles φ, θ, ψ (rad); the
            angle rates that follow are not used.

        Returns
        -------
        ESSPCOutput
            The thrust, the attitude references and the virtual vehicle's values.
        """
        p = self.params
        x, y, z, vx, vy, vz, phi, theta, psi = (float(v) for v in state[:9])
        ref = self.trajectory.evaluate(t)
        (xd, yd, zd), (vxd, vyd, vzd) = ref.position, ref.velocity
        # The virtual vehicle obeys the same Euler-discretised model as the error model
        # (eq. 21), so its input over [t, t + T) is the one that takes it from the reference
        # velocity at t to the reference velocity at t + T: the mean reference acceleration
        # over the hold interval, not the acceleration at t (which lags by T/2).
        v_next = self.trajectory.evaluate(t + p.sample_time).velocity
        axd, ayd, azd = ((v_next[i] - ref.velocity[i]) / p.sample_time for i in range(3))
        lead = p.feedforward_lead
        if lead:
            # The tilt reaches the vehicle through the attitude loop's reference filter,
            # delayed by ~2ζ_f/ω_f: take the horizontal feed-forward that much ahead.
            v_from = self.trajectory.evaluate(t + lead).velocity
            v_to = self.trajectory.evaluate(t + p.sample_time + lead).velocity
            axd, ayd = ((v_to[i] - v_from[i]) / p.sample_time for i in range(2))
        if self.observer is not None:
            # the virtual vehicle must also cancel the estimated disturbance acceleration
            d = self.observer.update(t, (vx, vy, vz), (phi, theta, psi))
            axd, ayd, azd = axd - d[0], ayd - d[1], azd - d[2]
        # Height loop (eq. 22, 26).
        tilt = math.cos(theta) * math.cos(phi)
        U1_ref = p.m * (p.g + azd) / tilt
        b = height_input_gain(p.sample_time, p.m, phi, theta)
        error = (z - zd, vz - vzd)
        if p.constrained:
            ones = np.ones(p.Nu_z)
            moves = self._height.bounded_moves(b, error, (p.U1_min - U1_ref) * ones,
                                               (p.U1_max - U1_ref) * ones)
        else:
            moves = self._height.moves(b, error)
        U1 = float(moves[0]) + U1_ref
        if self.observer is not None:
            self.observer.hold(U1, (phi, theta, psi))
        # x-y loop (eq. 23, 27) with U1 as the time-varying parameter; a floor of a tenth
        # of the hover thrust keeps u_ref = m a / U1 defined when the height loop asks for
        # (near) free fall.
        thrust = max(U1, 0.1 * p.m * p.g)
        b = xy_input_gain(p.sample_time, p.m, thrust)
        ux_ref, uy_ref = p.m * axd / thrust, p.m * ayd / thrust
        error = (x - xd, vx - vxd, y - yd, vy - vyd)
        if p.constrained:
            bound = math.sin(p.max_tilt)
            reference = np.tile([ux_ref, uy_ref], p.Nu_xy)
            moves = self._xy.bounded_moves(b, error, -bound - reference, bound - reference)
        else:
            moves = self._xy.moves(b, error)
        ux, uy = float(moves[0]) + ux_ref, float(moves[1]) + uy_ref
        phi_ref, theta_ref = tilt_from_virtual_inputs(ux, uy, psi, p.max_tilt)
        return ESSPCOutput(U1, phi_ref, theta_ref, ref.yaw, xd, yd, zd, U1_ref, ux_ref, uy_ref,
                           ux, uy)
