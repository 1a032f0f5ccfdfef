"""Linear analysis of the nonlinear H∞ attitude loop (paper §4, eqs. 29–41).

Error e = η_d − η (rad), state of the linear loop x = (∫e, e, ė) (rad·s, rad, rad/s), input
the disturbance moment τ_d added to τ_η (N·m). The plant is M_p(η) η̈ + C_p(η, η̇) η̇ = τ + τ_d;
the controller (:func:`quadcosim.models.hinf.control_torque`) uses the nominal M_c, C_c:
τ = M_c (η̈_d + K_D ė + K_P e + K_I ∫e) + C_c η̇.

Linearisation (frozen time, constant reference, η̈_d = 0):

* matched model (M_c = M_p), any (η, η̇): ë + K_D ė + K_P e + K_I ∫e = −M⁻¹ τ_d exactly, with
  K frozen at the operating point, so the poles are those of (sI + X)(s²I + k_d s I + k_i I),
  X = M⁻¹ (C + I/ω_u²);
* mismatched inertia, at rest (η̇ = 0, where C and the linearisation of C η̇ vanish):
  M_p ë = −M_c (K_D ė + K_P e + K_I ∫e) − τ_d.

Weighted error z of eqs. 29–31 with the weights of eq. 41 (S = 0, off-diagonal Q blocks 0):
z = W [x̂; u], W = diag(ω₁ I, ω₂ I, ω₃ I, ω_u I), x̂ = (η̇ − η̇_d, η − η_d, ∫(η − η_d)) = −(ė, e, ∫e)
(eq. 34) and u = −R⁻¹ T x̂ the *additional* effort of eq. 35/39, T = ρ [I, k_d I, k_i I],
T₁ = ρ I. The disturbance of the H∞ problem is ω = M T₁ M⁻¹ τ_d = ρ τ_d (eq. 36).

The gains K of eq. 41 do not depend on γ (the paper's remark): γ enters only through ρ,
which cancels in τ. At rest with a matched model the L2 gain ω → z is
ω_u √(1 + ω_u² ω₁²/ρ²) at ω = 0 (the spectral factor T(s) = ρ(s² + k_d s + k_i) makes
|W x̂| = (ω₁/ρ)|T x̂| on the imaginary axis), so the design level γ > ω_u (eq. 32's condition
γ > √σ_max(R)) fixes ρ = ω₁ ω_u² / √(γ² − ω_u²) and the nominal loop attains exactly γ. That is
the definition used here: choose γ, derive ρ, and measure ‖T_zω‖∞ at every other condition
(tilt, rates, inertia mismatch, sampling) against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from quadcosim.models.hinf import gain_matrices
from quadcosim.models.parameters import HinfParameters
from quadcosim.models.rigid_body import coriolis_matrix, inertia_matrix

from .margins import Value

#: Default design attenuation level γ (dimensionless); the paper gives none.
DEFAULT_GAMMA = 1.0


def _M(eta, inertia) -> np.ndarray:
    return np.array(inertia_matrix(eta[0], eta[1], *inertia))


def _C(eta, deta, inertia) -> np.ndarray:
    return np.array(coriolis_matrix(eta[0], eta[1], *deta, *inertia))


def nominal_inertia(params: HinfParameters) -> tuple[float, float, float]:
    """(Ixx, Iyy, Izz) the controller assumes (kg·m²).

    Parameters
    ----------
    params : HinfParameters
        Controller tuning, whose nominal inertia is returned.
    """
    return (params.Ixx, params.Iyy, params.Izz)


def rho_for_gamma(params: HinfParameters, gamma: float) -> float:
    """ρ = ω₁ ω_u² / √(γ² − ω_u²): the scale T₁ = ρ I for which the nominal loop attains γ.

    Parameters
    ----------
    params : HinfParameters
        Controller tuning (the weights ω₁ and ω_u of eq. 41).
    gamma : float
        Design attenuation level γ (dimensionless), > ω_u.

    Returns
    -------
    float
        ρ > 0, the positive scalar of T₁ = ρ I in eq. 35.

    Raises
    ------
    ValueError
        γ ≤ ω_u (eq. 32 requires γ > √σ_max(R) = ω_u).
    """
    if not gamma > params.wu:
        raise ValueError(f"attenuation level gamma = {gamma} must exceed w_u = {params.wu} "
                         "(eq. 32: gamma > sqrt(sigma_max(R)))")
    return params.w1 * params.wu**2 / math.sqrt(gamma**2 - params.wu**2)


def analytic_poles(params: HinfParameters, eta=(0.0, 0.0, 0.0),
                   deta=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Roots of (sI + X)(s²I + k_d s I + k_i I), X = M⁻¹(C + I/ω_u²), matched model (1/s).

    The closed-form poles of the linear error loop with the gains of eq. 41 (see the module
    notes), the reference for :func:`closed_loop_matrices`' eigenvalues.

    Parameters
    ----------
    params : HinfParameters
        Controller tuning; its nominal inertia is also the plant's.
    eta : 3 floats
        Operating attitude (φ, θ, ψ) (rad).
    deta : 3 floats
        Operating Euler-angle rates (rad/s).

    Returns
    -------
    array of 9 complex
        The three eigenvalues of −X, then each root of s² + k_d s + k_i three times.
    """
    inertia = nominal_inertia(params)
    X = np.linalg.solve(_M(eta, inertia), _C(eta, deta, inertia) + np.eye(3) / params.wu**2)
    quadratic = np.roots([1.0, params.kd, params.ki])
    return np.concatenate([-np.linalg.eigvals(X), np.repeat(quadratic, 3)])


def max_relative_root_distance(actual, expected) -> float:
    """max |a − e|/|e| over the best one-to-one matching of two multisets of roots.

    The matching minimises the sum of the distances |a − e| (the Hungarian algorithm of
    ``scipy.optimize.linear_sum_assignment``).

    Parameters
    ----------
    actual : array of complex
        Roots found numerically (e.g. eigenvalues), in any order (1/s).
    expected : array of complex
        Reference roots, as many, none zero (1/s).

    Returns
    -------
    float
        The largest relative distance of a matched pair (dimensionless).
    """
    from scipy.optimize import linear_sum_assignment

    actual, expected = np.asarray(actual), np.asarray(expected)
    rows, cols = linear_sum_assignment(np.abs(actual[:, None] - expected[None, :]))
    return float(np.max(np.abs(actual[rows] - expected[cols]) / np.abs(expected[cols])))


def closed_loop_matrices(params: HinfParameters, eta=(0.0, 0.0, 0.0), deta=(0.0, 0.0, 0.0),
                         plant_inertia: tuple[float, float, float] | None = None):
    """(A, B_d) of the linear error loop ẋ = A x + B_d τ_d, x = (∫e, e, ė).

    Parameters
    ----------
    params : HinfParameters
        Controller tuning and nominal inertia.
    eta, deta : 3 floats
        Operating attitude (rad) and Euler-angle rates (rad/s).
    plant_inertia : 3 floats, optional
        True (Ixx, Iyy, Izz) of the plant (kg·m²); the nominal inertia if omitted. A mismatch
        is only linearised at rest (``deta`` = 0), see the module notes.
    """
    nominal = nominal_inertia(params)
    plant_inertia = nominal if plant_inertia is None else tuple(plant_inertia)
    if plant_inertia != nominal and any(deta):
        raise ValueError("an inertia mismatch is linearised at rest only (deta = 0)")
    M_c, C_c = _M(eta, nominal), _C(eta, deta, nominal)
    M_p = _M(eta, plant_inertia)
    KD, KP, KI = gain_matrices(M_c, C_c, params)
    Z, I3 = np.zeros((3, 3)), np.eye(3)
    M_p_inv = np.linalg.inv(M_p)
    A = np.block([[Z, I3, Z], [Z, Z, I3],
                  [-M_p_inv @ M_c @ KI, -M_p_inv @ M_c @ KP, -M_p_inv @ M_c @ KD]])
    B = np.vstack([Z, Z, -M_p_inv])
    return A, B


def performance_output(params: HinfParameters, rho: float) -> np.ndarray:
    """C_z (12 × 9) with z = C_z x: z = W [x̂; u], x̂ = −(ė, e, ∫e), u = −R⁻¹ T x̂.

    The cost variable of eq. 29 with h(x̂) = x̂ and the weights of eq. 41, u the additional
    effort of eq. 39 with S = 0.

    Parameters
    ----------
    params : HinfParameters
        Controller tuning (ω₁, ω₂, ω₃, ω_u, and k_d, k_i of eq. 41).
    rho : float
        Scale ρ of T₁ = ρ I (:func:`rho_for_gamma`).

    Returns
    -------
    array of shape (12, 9)
        Rows z (ω₁ x̂₁, ω₂ x̂₂, ω₃ x̂₃, ω_u u), columns the loop state x = (∫e, e, ė).
    """
    I3, Z = np.eye(3), np.zeros((3, 3))
    # columns: ∫e, e, ė
    x_hat = -np.block([[Z, Z, I3], [Z, I3, Z], [I3, Z, Z]])
    T = rho * np.hstack([I3, params.kd * I3, params.ki * I3])
    u = -(T @ x_hat) / params.wu**2
    W = np.diag([params.w1] * 3 + [params.w2] * 3 + [params.w3] * 3 + [params.wu] * 3)
    return W @ np.vstack([x_hat, u])


def disturbance_to_z(params: HinfParameters, gamma: float = DEFAULT_GAMMA, eta=(0.0, 0.0, 0.0),
                     deta=(0.0, 0.0, 0.0),
                     plant_inertia: tuple[float, float, float] | None = None
                     ) -> control.StateSpace:
    """Continuous StateSpace from the H∞ disturbance ω = ρ τ_d (eq. 36) to z (eq. 29).

    Parameters
    ----------
    params : HinfParameters
        Controller tuning and nominal inertia.
    gamma : float
        Design attenuation level γ (dimensionless), which fixes ρ (:func:`rho_for_gamma`).
    eta, deta : 3 floats
        Operating attitude (rad) and Euler-angle rates (rad/s).
    plant_inertia : 3 floats, optional
        True (Ixx, Iyy, Izz) of the plant (kg·m²); the nominal inertia if omitted (a
        mismatch only at rest, see :func:`closed_loop_matrices`).

    Returns
    -------
    control.StateSpace
        9 states (∫e, e, ė), 3 inputs ω, 12 outputs z; its H∞ norm is the L2 gain of
        eq. 30, γ for the nominal loop at rest.
    """
    rho = rho_for_gamma(params, gamma)
    A, B = closed_loop_matrices(params, eta, deta, plant_inertia)
    return control.ss(A, B / rho, performance_output(params, rho), np.zeros((12, 3)))


def torque_to_angle_error(params: HinfParameters, eta=(0.0, 0.0, 0.0), deta=(0.0, 0.0, 0.0),
                          plant_inertia: tuple[float, float, float] | None = None
                          ) -> control.StateSpace:
    """Continuous StateSpace from τ_d (N·m) to the angle error e (rad): a γ-free measure.

    Parameters
    ----------
    params : HinfParameters
        Controller tuning and nominal inertia.
    eta, deta : 3 floats
        Operating attitude (rad) and Euler-angle rates (rad/s).
    plant_inertia : 3 floats, optional
        True (Ixx, Iyy, Izz) of the plant (kg·m²); the nominal inertia if omitted.

    Returns
    -------
    control.StateSpace
        9 states (∫e, e, ė), 3 inputs τ_d (N·m), 3 outputs e (rad).
    """
    A, B = closed_loop_matrices(params, eta, deta, plant_inertia)
    C = np.hstack([np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))])
    return control.ss(A, B, C, np.zeros((3, 3)))


def hinf_norm(sys: control.StateSpace) -> tuple[float, float]:
    """(‖sys‖∞, peak frequency in rad/s) with slycot's AB13DD; inf if unstable.

    Parameters
    ----------
    sys : control.StateSpace
        A continuous-time system.

    Returns
    -------
    norm : float
        ‖sys‖∞ (output units per input unit), ``inf`` if a pole has real part ≥ 0.
    frequency : float
        Frequency of the peak (rad/s), NaN for an unstable system.
    """
    poles = np.linalg.eigvals(sys.A)
    if np.any(poles.real >= 0):
        return math.inf, math.nan
    peak, frequency = control.linfnorm(sys, tol=1e-10)
    return float(peak), float(frequency)


# -- the sampled loop ----------------------------------------------------------------------

def sampled_loop_matrix(params: HinfParameters, step: float, eta=(0.0, 0.0, 0.0),
                        plant_inertia: tuple[float, float, float] | None = None) -> np.ndarray:
    """Closed-loop transition matrix of the sampled attitude loop at rest, state (I, η, η̇).

    The controller samples at t_k, holds τ_k over [t_k, t_k + h) (zero-order hold) and
    advances its integral by forward Euler, I_{k+1} = I_k + h e_k, as
    :class:`quadcosim.models.hinf.HinfAttitudeController` does; the plant η̈ = M_p⁻¹ τ is
    discretised exactly for the held input. Reference constant (deviations about it).

    Parameters
    ----------
    params : HinfParameters
        Controller tuning and nominal inertia.
    step : float
        Sample step h of the controller (s).
    eta : 3 floats
        Attitude at rest (rad) at which M is frozen.
    plant_inertia : 3 floats, optional
        True (Ixx, Iyy, Izz) of the plant (kg·m²); the nominal inertia if omitted.

    Returns
    -------
    array of shape (9, 9)
        x_{k+1} = Φ x_k for x = (∫e, η, η̇) in (rad·s, rad, rad/s).
    """
    nominal = nominal_inertia(params)
    plant_inertia = nominal if plant_inertia is None else tuple(plant_inertia)
    M_c = _M(eta, nominal)
    KD, KP, KI = gain_matrices(M_c, np.zeros((3, 3)), params)
    M_p_inv = np.linalg.inv(_M(eta, plant_inertia))
    h, I3, Z = step, np.eye(3), np.zeros((3, 3))
    # τ_k = M_c (K_D ė + K_P e + K_I I) with e = −η, ė = −η̇
    F = np.hstack([M_c @ KI, -M_c @ KP, -M_c @ KD])
    plant_A = np.block([[I3, h * I3], [Z, I3]])
    plant_B = np.vstack([0.5 * h * h * M_p_inv, h * M_p_inv])
    top = np.hstack([I3, -h * I3, Z])
    bottom = np.hstack([np.zeros((6, 3)), plant_A]) + plant_B @ F
    return np.vstack([top, bottom])


def sampled_spectral_radius(params: HinfParameters, step: float, **kwargs) -> float:
    """Spectral radius of :func:`sampled_loop_matrix` (< 1 ⇔ the sampled loop is stable).

    Parameters
    ----------
    params : HinfParameters
        Controller tuning and nominal inertia.
    step : float
        Sample step h (s).
    **kwargs
        ``eta`` and ``plant_inertia``, passed on to :func:`sampled_loop_matrix`.
    """
    return float(np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(params, step, **kwargs)))))


def largest_stable_step(params: HinfParameters, low: float = 1e-5, high: float = 0.1,
                        tol: float = 1e-9, **kwargs) -> Value:
    """Largest sample step h (s) of the attitude loop with spectral radius < 1.

    A geometric scan from ``low`` finds the first unstable step, then bisection narrows the
    edge to ``tol`` (s).

    Parameters
    ----------
    params : HinfParameters
        Controller tuning and nominal inertia.
    low, high : float
        Range of the scan (s): 200 steps spaced geometrically from ``low`` to ``high``.
    tol : float
        Width of the final bracket (s).
    **kwargs
        ``eta`` and ``plant_inertia``, passed on to :func:`sampled_loop_matrix`.

    Returns
    -------
    Value
        The largest step found stable (s); ``> high`` if the loop is stable on the whole
        scan, undefined if it is unstable already at ``low``.
    """
    if sampled_spectral_radius(params, low, **kwargs) >= 1.0:
        return Value.none(f"unstable at every step scanned, already at h = {low * 1e3:g} ms")
    grid = np.geomspace(low, high, 200)
    stable = low
    for h in grid[1:]:
        if sampled_spectral_radius(params, h, **kwargs) >= 1.0:
            unstable = h
            break
        stable = h
    else:
        return Value.beyond(high, f"stable at every step scanned, up to {high * 1e3:g} ms")
    while unstable - stable > tol:
        mid = 0.5 * (stable + unstable)
        if sampled_spectral_radius(params, mid, **kwargs) < 1.0:
            stable = mid
        else:
            unstable = mid
    return Value(stable)


@dataclass
class AttitudeCase:
    """Linear attitude loop at one condition.

    Attributes
    ----------
    label : str
    plant_inertia : 3 floats (kg·m²)
    poles : array (1/s)
    hinf_z : Value
        ‖T_zω‖∞ (dimensionless), ω = ρ τ_d; ∞ for an unstable loop.
    hinf_z_frequency : Value
        Frequency of that peak (rad/s); undefined for an unstable loop.
    hinf_angle : Value
        ‖τ_d → e‖∞ (rad per N·m); ∞ for an unstable loop.
    instability : str or None
        Why the loop is unstable (a pole in Re s ≥ 0), None if it is stable.
    """

    label: str
    plant_inertia: tuple
    poles: np.ndarray
    hinf_z: Value
    hinf_z_frequency: Value
    hinf_angle: Value
    instability: str | None = None

    def to_json(self) -> dict:
        """JSON-ready once :func:`quadcosim.analysis.margins.json_ready` writes its Values:
        the label, the plant inertia (kg·m²), the poles sorted by real part with the slowest
        and fastest real parts (1/s), ``instability`` (null if stable), and the two H∞ norms
        with the peak frequency (rad/s)."""
        order = np.argsort(self.poles.real)
        return {"label": self.label, "plant_inertia_kg_m2": list(self.plant_inertia),
                "poles": [{"re": float(p.real), "im": float(p.imag)} for p in self.poles[order]],
                "slowest_pole_re": float(np.max(self.poles.real)),
                "fastest_pole_re": float(np.min(self.poles.real)),
                "instability": self.instability,
                "hinf_norm_omega_to_z": self.hinf_z,
                "hinf_peak_frequency_rad_s": self.hinf_z_frequency,
                "hinf_norm_tau_to_angle_error_rad_per_Nm": self.hinf_angle}


def attitude_case(params: HinfParameters, label: str, inertia_scale: float = 1.0,
                  gamma: float = DEFAULT_GAMMA, eta=(0.0, 0.0, 0.0),
                  plant_inertia=None) -> AttitudeCase:
    """Poles and norms of the attitude loop at rest at attitude ``eta``.

    Parameters
    ----------
    params : HinfParameters
        The controller (weights, nominal inertia).
    label : str
        Name of the case.
    inertia_scale : float
        The plant's inertia as a multiple of the controller's nominal one (when
        ``plant_inertia`` is not given).
    gamma : float
        Design attenuation level γ.
    eta : 3 floats
        Attitude of the linearisation (rad).
    plant_inertia : 3 floats, optional
        The plant's (Ixx, Iyy, Izz) (kg·m²).

    Returns
    -------
    AttitudeCase
    """
    inertia = tuple(plant_inertia) if plant_inertia is not None else \
        tuple(inertia_scale * v for v in nominal_inertia(params))
    A, _ = closed_loop_matrices(params, eta, plant_inertia=inertia)
    poles = np.linalg.eigvals(A)
    slowest = float(np.max(poles.real))
    unstable = (f"loop unstable, a pole at Re s = {slowest:.3g} 1/s ≥ 0" if slowest >= 0
                else None)
    hz, wz = hinf_norm(disturbance_to_z(params, gamma, eta, plant_inertia=inertia))
    he, _ = hinf_norm(torque_to_angle_error(params, eta, plant_inertia=inertia))
    reason = unstable or "no finite norm from AB13DD"
    return AttitudeCase(label, inertia, poles, Value.of(hz, reason), Value.of(wz, reason),
                        Value.of(he, reason), unstable)


def attitude_along_run(time: np.ndarray, columns: dict, params: HinfParameters,
                       gamma: float = DEFAULT_GAMMA, every: float = 0.2) -> dict:
    """Frozen-time slowest pole, fastest pole and ‖T_zω‖∞ along a recorded run (matched model).

    Uses ``plant.phi/theta/psi`` and ``plant.dphi/dtheta/dpsi`` every ``every`` seconds.

    Parameters
    ----------
    time : array of shape (n,)
        Recorded instants (s), increasing from 0.
    columns : dict
        ``instance.variable`` → array of shape (n,) (angles in rad, rates in rad/s).
    params : HinfParameters
        Controller tuning and nominal inertia (also the plant's here).
    gamma : float
        Design attenuation level γ (dimensionless).
    every : float
        Spacing of the analysed instants (s); each is the first recorded sample at or
        after a multiple of it.

    Returns
    -------
    dict of arrays
        ``time`` (s), ``slowest`` and ``fastest`` pole real parts (1/s), ``hinf_z``
        (dimensionless).
    """
    index = np.unique(np.searchsorted(time, np.arange(0.0, time[-1] + 1e-12, every) - 1e-12))
    index = index[index < len(time)]
    names = ("phi", "theta", "psi")
    out = {"time": time[index], "slowest": [], "fastest": [], "hinf_z": []}
    for i in index:
        eta = tuple(float(columns[f"plant.{n}"][i]) for n in names)
        deta = tuple(float(columns[f"plant.d{n}"][i]) for n in names)
        A, _ = closed_loop_matrices(params, eta, deta)
        poles = np.linalg.eigvals(A)
        out["slowest"].append(float(np.max(poles.real)))
        out["fastest"].append(float(np.min(poles.real)))
        out["hinf_z"].append(hinf_norm(disturbance_to_z(params, gamma, eta, deta))[0])
    return {k: np.asarray(v) for k, v in out.items()}
