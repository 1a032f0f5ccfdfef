"""Nonlinear H∞ attitude controller (paper §4, eqs. 34–41).

With the error e = η_d − η (so that every feedback term of the law is negative feedback;
the paper's eq. 40 writes "− K_I ∫η̃", see docs/paper-notes.md) the control law is

    τ = M(η) (η̈_d + K_D ė + K_P e + K_I ∫e) + C(η, η̇) η̇,

with the gains of eq. 41 (weights of eq. 41, S = 0):

    X   = M⁻¹ (C + I/ω_u²),
    K_D = k_d I + X,   K_P = k_i I + k_d X,   K_I = k_i X,
    k_d = √(ω₂² + 2ω₁ω₃)/ω₁,   k_i = ω₃/ω₁.

M and C are the controller's *nominal* model. With a perfect model the error obeys
ë + K_D ė + K_P e + K_I ∫e = 0, which for constant M, C factors as
(sI + X)(s²I + k_d s I + k_i I) applied to ∫e.

Because M X = C + I/ω_u², the law is evaluated without inverting M:

    τ = M (η̈_d + k_d ė + k_i e) + (C + I/ω_u²)(ė + k_d e + k_i ∫e) + C η̇.

The references η̇_d, η̈_d that the law needs are not produced by the E-SSPC (it holds
piecewise-constant angle references); a critically damped second-order reference filter per
axis turns them into a smooth η_d with its first two derivatives. The filter starts at the
measured attitude at rest, so the first step does not see a jump in η_d.

Optionally (off in the paper) the moments are saturated to ±tau_max, with conditional
integration as anti-windup (:func:`saturate_with_anti_windup`; docs/tracking.md).
"""

from __future__ import annotations

import math

import numpy as np

from .discretise import expm
from .parameters import HinfParameters, ParameterError
from .rigid_body import coriolis_matrix, inertia_matrix, mat_vec


def gain_matrices(M: np.ndarray, C: np.ndarray,
                  params: HinfParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K_D, K_P, K_I of eq. 41 for given M(η), C(η, η̇) (3×3 arrays); units 1/s, 1/s², 1/s³.

    The law (:func:`control_torque`) is evaluated without forming them (module docstring);
    they serve the linear analysis of the loop and checks of the law against eq. 40 as
    printed.

    Parameters
    ----------
    M : array of shape (3, 3)
        Nominal inertia matrix M(η) of eq. 10 (kg·m²).
    C : array of shape (3, 3)
        Nominal Coriolis matrix C(η, η̇) of eq. 16 (kg·m²/s).
    params : HinfParameters
        The weights ω₁, ω₂, ω₃, ω_u of eq. 41 (through k_d, k_i and ω_u).

    Returns
    -------
    K_D, K_P, K_I : arrays of shape (3, 3)
        k_d I + X, k_i I + k_d X and k_i X with X = M⁻¹ (C + I/ω_u²).
    """
    X = np.linalg.solve(M, C + np.eye(3) / params.wu**2)
    kd, ki = params.kd, params.ki
    return kd * np.eye(3) + X, ki * np.eye(3) + kd * X, ki * X


def control_torque(params: HinfParameters, eta, deta, e, de, integral, ddeta_d):
    """The law of eq. 40 (sign-corrected) with the gains of eq. 41, in N·m.

    Parameters
    ----------
    params : HinfParameters
        Weights and nominal inertia.
    eta, deta : 3 floats
        Measured attitude (rad) and Euler-angle rates (rad/s).
    e, de, integral : 3 floats
        e = η_d − η (rad), ė = η̇_d − η̇ (rad/s) and ∫e dt (rad·s).
    ddeta_d : 3 floats
        Reference acceleration η̈_d (rad/s²).
    """
    p = params
    M = inertia_matrix(eta[0], eta[1], p.Ixx, p.Iyy, p.Izz)
    C = coriolis_matrix(eta[0], eta[1], deta[0], deta[1], deta[2], p.Ixx, p.Iyy, p.Izz)
    kd, ki, r_inv = p.kd, p.ki, 1.0 / p.wu**2
    a = mat_vec(M, tuple(ddeta_d[i] + kd * de[i] + ki * e[i] for i in range(3)))
    v = tuple(de[i] + kd * e[i] + ki * integral[i] for i in range(3))
    b = mat_vec(C, v)
    c = mat_vec(C, deta)
    return tuple(a[i] + b[i] + r_inv * v[i] + c[i] for i in range(3))


def saturate_with_anti_windup(tau, e, tau_max, anti_windup: bool):
    """Moments clipped to ±tau_max, and which axes may integrate their error this step.

    Conditional integration (clamping): the moment grows with the error integral (its
    coefficient in the law is k_i (C + I/ω_u²), diagonal k_i/ω_u² > 0 at rest), so an axis
    whose moment is clipped and whose error e_i has the sign of the unclipped τ_i would only
    wind the integral further into saturation: its integral is held. Without anti-windup every
    axis integrates.

    Parameters
    ----------
    tau : 3 floats
        Unclipped moments (N·m).
    e : 3 floats
        Attitude errors η_d − η (rad).
    tau_max : 3 floats
        Bounds (N·m), > 0.
    anti_windup : bool
        Hold the integral of saturated axes as described.

    Returns
    -------
    (tuple of 3 floats, tuple of 3 bools)
        The clipped moments and, per axis, whether the integral advances.
    """
    clipped = tuple(min(max(tau[i], -tau_max[i]), tau_max[i]) for i in range(3))
    if not anti_windup:
        return clipped, (True, True, True)
    return clipped, tuple(clipped[i] == tau[i] or e[i] * tau[i] <= 0.0 for i in range(3))


class ReferenceFilter:
    """Per-axis filter η̈_d = ω²(r − η_d) − 2ζω η̇_d, discretised exactly for a held r.

    Parameters
    ----------
    omega : float
        Natural frequency (rad/s).
    zeta : float
        Damping ratio.
    step : float
        Step at which the filter is advanced (s).
    """

    def __init__(self, omega: float, zeta: float, step: float):
        self.omega, self.zeta, self.step = omega, zeta, step
        A = np.array([[0.0, 1.0, 0.0], [-omega**2, -2.0 * zeta * omega, omega**2], [0, 0, 0]])
        E = expm(A * step)  # augmented with the held input as a third state
        self._phi = tuple(tuple(float(v) for v in row[:2]) for row in E[:2])
        self._gamma = (float(E[0, 2]), float(E[1, 2]))

    def acceleration(self, position: float, velocity: float, r: float) -> float:
        """η̈_d (rad/s²) at the current filter state and input r (rad).

        Parameters
        ----------
        position : float
            Filter output η_d of the axis (rad).
        velocity : float
            Its rate η̇_d (rad/s).
        r : float
            The held attitude reference the filter follows (rad).
        """
        return self.omega**2 * (r - position) - 2.0 * self.zeta * self.omega * velocity

    def advance(self, position: float, velocity: float, r: float) -> tuple[float, float]:
        """Filter state one step later (rad, rad/s).

        Exact for r held over the step (the transition matrix e^{A·step} of the filter
        augmented with r as a constant state).

        Parameters
        ----------
        position : float
            Filter output η_d of the axis now (rad).
        velocity : float
            Its rate η̇_d now (rad/s).
        r : float
            The attitude reference held over the step (rad).

        Returns
        -------
        tuple of 2 floats
            η_d (rad) and η̇_d (rad/s) one step later.
        """
        (a, b), (c, d) = self._phi
        g1, g2 = self._gamma
        return (a * position + b * velocity + g1 * r, c * position + d * velocity + g2 * r)


class HinfAttitudeController:
    """The nonlinear H∞ attitude controller as a sampled-data controller.

    Parameters
    ----------
    params : HinfParameters
        Weights, nominal inertia and reference filter.
    step : float
        Sample time at which :meth:`compute` is called (s); the integral of the error and the
        reference filter advance by this step on each call.

    Notes
    -----
    The internal state (filter position and rate per axis, error integral, whether it has
    been initialised) is exposed by :meth:`get_state` / :meth:`set_state` so that FMUs can
    save and restore it.
    """

    def __init__(self, params: HinfParameters, step: float):
        self.params = params.validate()
        if not (math.isfinite(step) and step > 0.0):
            raise ParameterError(f"parameter 'step' must be a finite number > 0, got {step!r}")
        self.step = step
        self.filter = ReferenceFilter(params.ref_filter_omega, params.ref_filter_zeta, step)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first :meth:`compute`: the reference filter starts
        again at the next measured attitude, at rest; error integral and recorded reference
        zero."""
        self.initialised = False
        self.eta_d = [0.0, 0.0, 0.0]
        self.deta_d = [0.0, 0.0, 0.0]
        self.integral = [0.0, 0.0, 0.0]
        zero = (0.0, 0.0, 0.0)
        self.last_reference = (zero, zero, zero)

    def get_state(self) -> tuple:
        """The complete internal state as nested tuples of floats (picklable)."""
        return (self.initialised, tuple(self.eta_d), tuple(self.deta_d), tuple(self.integral),
                self.last_reference)

    def set_state(self, state: tuple) -> None:
        """Restore an internal state.

        Parameters
        ----------
        state : tuple
            What :meth:`get_state` returned: whether initialised, η_d (rad), η̇_d (rad/s),
            ∫e (rad·s) and the last reference (η_d, η̇_d, η̈_d).
        """
        initialised, eta_d, deta_d, integral, last_reference = state
        self.initialised = bool(initialised)
        self.eta_d, self.deta_d, self.integral = list(eta_d), list(deta_d), list(integral)
        self.last_reference = tuple(tuple(v) for v in last_reference)

    def compute(self, ref: tuple[float, float, float], eta: tuple[float, float, float],
                deta: tuple[float, float, float]) -> tuple[float, float, float]:
        """Moments τ_η (N·m) held over the next step, from the attitude references (rad), the
        measured attitude η (rad) and its rates η̇ (rad/s); advances the internal state.

        The law of eq. 40 with the gains of eq. 41 (:func:`control_torque`) at the current
        filter state and error integral, clipped in the torque-limited mode; then the
        integral advances by one step of forward Euler and the filter by one exact step.

        Parameters
        ----------
        ref : 3 floats
            Attitude references (φ_ref, θ_ref, ψ_ref) of the E-SSPC, held (rad).
        eta : 3 floats
            Measured attitude η = (φ, θ, ψ) (rad).
        deta : 3 floats
            Measured Euler-angle rates η̇ (rad/s).

        Returns
        -------
        tuple of 3 floats
            The generalised moments τ_η (N·m).
        """
        p = self.params
        if not self.initialised:
            self.eta_d, self.deta_d = list(eta), [0.0, 0.0, 0.0]
            self.initialised = True
        f = self.filter
        dd = tuple(f.acceleration(self.eta_d[i], self.deta_d[i], ref[i]) for i in range(3))
        e = tuple(self.eta_d[i] - eta[i] for i in range(3))
        de = tuple(self.deta_d[i] - deta[i] for i in range(3))
        ie = self.integral
        tau = control_torque(p, eta, deta, e, de, ie, dd)
        self.last_reference = (tuple(self.eta_d), tuple(self.deta_d), dd)
        # advance: error integral (forward Euler over the held step) and reference filter
        h = self.step
        if p.torque_limits:
            tau, integrate = saturate_with_anti_windup(tau, e, p.tau_max, p.anti_windup)
            self.integral = [ie[i] + h * e[i] if integrate[i] else ie[i] for i in range(3)]
        else:
            self.integral = [ie[i] + h * e[i] for i in range(3)]
        for i in range(3):
            self.eta_d[i], self.deta_d[i] = f.advance(self.eta_d[i], self.deta_d[i], ref[i])
        return tau

    def io_stepper(self, values, inputs: int, outputs: int):
        """A function ``advance() -> bool`` that computes one sample on a flat float buffer.

        ``advance()`` reads ref (3), η (3), η̇ (3) from ``values[inputs:inputs + 9]``, calls
        :meth:`compute`, and writes τ (3), η_d (3, the filtered reference the moment tracks)
        and ∫e up to the sample (3) to ``values[outputs:outputs + 9]``. It returns False,
        writing nothing, when a moment is not finite.

        Parameters
        ----------
        values : ctypes array of c_double
            The buffer (the FMU's variable values, indexed by value reference).
        inputs, outputs : int
            Offsets of the inputs and the outputs in it.
        """
        def advance() -> bool:
            r1, r2, r3, p, q, r, dp, dq, dr = values[inputs:inputs + 9]
            integral = self.integral  # ∫e up to now: compute() binds a new list
            tau = self.compute((r1, r2, r3), (p, q, r), (dp, dq, dr))
            if not all(map(math.isfinite, tau)):
                return False
            values[outputs:outputs + 9] = (*tau, *self.last_reference[0], *integral)
            return True

        return advance
