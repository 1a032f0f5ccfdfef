"""Parameter sets with the paper's defaults (Raffo, Ortega, Rubio, IFAC 2008, §5).

All quantities are SI: kg, m, s, N, N·m, kg·m², rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


class ParameterError(ValueError):
    """A parameter is outside its valid range; the message names the parameter."""


def _require(condition: bool, name: str, expected: str, value) -> None:
    if not condition:
        raise ParameterError(f"parameter '{name}' must be {expected}, got {value!r}")


def _positive(name: str, value: float) -> None:
    _require(math.isfinite(value) and value > 0.0, name, "a finite number > 0", value)


@dataclass(frozen=True)
class QuadrotorParameters:
    """Physical parameters of the quadrotor (paper §5).

    Attributes
    ----------
    m : float
        Mass (kg).
    g : float
        Gravitational acceleration (m/s²).
    l : float
        Arm length, centre of mass to rotor axis (m). Used only by the rotor-level mode.
    Ixx, Iyy, Izz : float
        Principal moments of inertia about the body axes (kg·m²).
    """

    m: float = 0.74
    g: float = 9.81
    l: float = 0.21
    Ixx: float = 0.004
    Iyy: float = 0.004
    Izz: float = 0.0084

    def validate(self) -> QuadrotorParameters:
        """``self`` if m, l and the inertias are finite and > 0 and g is finite and ≥ 0;
        otherwise a ParameterError naming the first bad parameter."""
        for name in ("m", "l", "Ixx", "Iyy", "Izz"):
            _positive(name, getattr(self, name))
        _require(math.isfinite(self.g) and self.g >= 0.0, "g", "a finite number >= 0", self.g)
        # No triangle-inequality check: the paper's own values (Izz = 0.0084 > Ixx + Iyy)
        # violate it slightly; see docs/paper-notes.md.
        return self

    def with_inertia_scale(self, scale: float) -> QuadrotorParameters:
        """The same vehicle with every moment of inertia multiplied by ``scale``."""
        return replace(self, Ixx=self.Ixx * scale, Iyy=self.Iyy * scale, Izz=self.Izz * scale)


@dataclass(frozen=True)
class RotorLimits:
    """Rotor-level actuation (off by default: the paper applies U1 and τ directly).

    '+' configuration in the body frame (x forward, z up): rotor 1 at (l, 0, 0), rotor 2 at
    (0, l, 0), rotor 3 at (-l, 0, 0), rotor 4 at (0, -l, 0). Rotors 1 and 3 turn one way,
    2 and 4 the other, so the yaw moment is k (f1 - f2 + f3 - f4).

    Attributes
    ----------
    thrust_min, thrust_max : float
        Bounds on each rotor's thrust (N).
    yaw_coefficient : float
        Ratio of a rotor's reaction moment to its thrust (m), i.e. τ_z,i = ±k f_i.
    """

    thrust_min: float = 0.0
    thrust_max: float = 4.0
    yaw_coefficient: float = 0.016

    def validate(self) -> RotorLimits:
        """``self`` if 0 ≤ thrust_min < thrust_max (finite) and yaw_coefficient > 0;
        otherwise a ParameterError naming the first bad parameter."""
        _require(math.isfinite(self.thrust_min) and self.thrust_min >= 0.0,
                 "thrust_min", "a finite number >= 0", self.thrust_min)
        _require(math.isfinite(self.thrust_max) and self.thrust_max > self.thrust_min,
                 "thrust_max", f"a finite number > thrust_min = {self.thrust_min}", self.thrust_max)
        _positive("yaw_coefficient", self.yaw_coefficient)
        return self


#: Longest E-SSPC horizon (samples). The x-y prediction matrix is 4 N2 × 2 Nu and is formed
#: and solved at every sample, a cost that grows as N2 Nu²: ≈ 0.3 GFLOP a sample at 200.
MAX_HORIZON = 200


@dataclass(frozen=True)
class ESSPCParameters:
    """Tuning of the error-model state-space predictive controller (paper §3 and §5).

    Attributes
    ----------
    sample_time : float
        Sample time T of the predictive controller (s). The paper does not give it; the
        default 0.2 s is justified in ``docs/paper-notes.md`` (with N2 = Nu = 3 the
        controller needs T of this order to act on the error at all).
    N2_z, Nu_z : int
        Prediction and control horizons of the height controller (samples, at most
        :data:`MAX_HORIZON`).
    Qz : tuple of 2 floats
        Diagonal of the height-error weight (z error, w0 error).
    Rz : float
        Weight of the thrust error Ũ1 (N⁻²).
    N2_xy, Nu_xy : int
        Horizons of the x–y controller (samples).
    Qxy : tuple of 4 floats
        Diagonal of the x–y error weight (x, u0, y, v0).
    Rxy : tuple of 2 floats
        Diagonal of the virtual-input error weight (ũx, ũy; dimensionless inputs).
    m, g : float
        *Nominal* mass (kg) and gravity (m/s²) used by the controller's model.
    max_tilt : float
        Largest roll/pitch reference the controller will command (rad). The default, just
        below π/2, only keeps eq. 19's inversion defined; it is not a tuning limit.
    constrained : bool
        Solve eqs. 24 with input constraints as a QP (DAQP) instead of the closed form of
        eqs. 26–27. Off by default: the paper runs unconstrained.
    U1_min, U1_max : float
        Thrust bounds of the constrained mode (N).
    feedforward_lead : float
        Time d (s) by which the horizontal feed-forward is taken ahead of the sample: the
        virtual vehicle's inputs u_ref use the mean reference acceleration over
        [t + d, t + T + d] instead of [t, t + T]. The attitude references reach the vehicle
        through the H∞ controller's reference filter, whose delay is 2ζ_f/ω_f (0.1 s for the
        paper's filter); d = 2ζ_f/ω_f cancels it (docs/tracking.md). 0 is the paper's law.
        The thrust's feed-forward is not advanced: U1 acts on the plant directly.
    disturbance_observer : bool
        Estimate the unmeasured acceleration A/m of eq. 15 (wind, a mass error) from the
        measured velocity change and the held thrust, and let the virtual vehicle cancel it
        (:class:`quadcosim.models.esspc.DisturbanceObserver`). Off in the paper.
    observer_time_constant : float
        Time constant τ of the observer's low-pass (s).

    In the constrained mode the virtual inputs are bounded by |u_x|, |u_y| ≤ sin(max_tilt).
    """

    sample_time: float = 0.2
    N2_z: int = 3
    Nu_z: int = 3
    Qz: tuple[float, float] = (1.0, 1.0)
    Rz: float = 0.01
    N2_xy: int = 3
    Nu_xy: int = 3
    Qxy: tuple[float, float, float, float] = (5.0, 1.0, 5.0, 1.0)
    Rxy: tuple[float, float] = (90.0, 90.0)
    m: float = 0.74
    g: float = 9.81
    max_tilt: float = 1.5
    constrained: bool = False
    U1_min: float = 0.0
    U1_max: float = 16.0
    feedforward_lead: float = 0.0
    disturbance_observer: bool = False
    observer_time_constant: float = 0.5

    def validate(self) -> ESSPCParameters:
        """``self`` if every field is in its range, otherwise a ParameterError naming the
        first bad parameter: T > 0, integer horizons in [1, MAX_HORIZON] with Nu ≤ N2,
        weights finite and ≥ 0 with Rz and Rxy > 0, m and g > 0, 0 < max_tilt < π/2,
        0 ≤ U1_min < U1_max, feedforward_lead ≥ 0 and observer_time_constant > 0."""
        _positive("sample_time", self.sample_time)
        for name in ("N2_z", "Nu_z", "N2_xy", "Nu_xy"):
            value = getattr(self, name)
            _require(isinstance(value, int) and 1 <= value <= MAX_HORIZON, name,
                     f"an integer in [1, {MAX_HORIZON}]", value)
        _require(self.Nu_z <= self.N2_z, "Nu_z", f"<= N2_z = {self.N2_z}", self.Nu_z)
        _require(self.Nu_xy <= self.N2_xy, "Nu_xy", f"<= N2_xy = {self.N2_xy}", self.Nu_xy)
        for name, size in (("Qz", 2), ("Qxy", 4), ("Rxy", 2)):
            values = getattr(self, name)
            _require(len(values) == size and all(math.isfinite(v) and v >= 0 for v in values),
                     name, f"{size} finite weights >= 0", values)
        _positive("Rz", self.Rz)
        for index, value in enumerate(self.Rxy):
            _positive(f"Rxy[{index}]", value)
        _positive("m", self.m)
        _positive("g", self.g)
        _require(0.0 < self.max_tilt < math.pi / 2, "max_tilt", "in (0, π/2) rad", self.max_tilt)
        _require(math.isfinite(self.U1_min) and self.U1_min >= 0.0, "U1_min",
                 "a finite number >= 0", self.U1_min)
        _require(math.isfinite(self.U1_max) and self.U1_max > self.U1_min, "U1_max",
                 f"a finite number > U1_min = {self.U1_min}", self.U1_max)
        _require(math.isfinite(self.feedforward_lead) and self.feedforward_lead >= 0.0,
                 "feedforward_lead", "a finite number >= 0", self.feedforward_lead)
        _positive("observer_time_constant", self.observer_time_constant)
        return self


@dataclass(frozen=True)
class HinfParameters:
    """Tuning of the nonlinear H∞ attitude controller (paper §4 and §5).

    Attributes
    ----------
    w1, w2, w3, wu : float
        Weights ω₁, ω₂, ω₃ (on the rate, angle and integral errors) and ω_u (on the
        control effort) of eq. 41.
    Ixx, Iyy, Izz : float
        *Nominal* inertia used by the controller (kg·m²); the plant may differ.
    ref_filter_omega : float
        Natural frequency of the critically damped reference filter that produces
        η_d, η̇_d, η̈_d from the slow attitude references (rad/s).
    ref_filter_zeta : float
        Damping ratio of that filter (1 = critically damped, no overshoot).
    torque_limits : bool
        Saturate the commanded moments to ±tau_max (off by default, as in the paper).
    tau_max : tuple of 3 floats
        Bounds of the roll, pitch and yaw moments in the torque-limited mode (N·m); the
        defaults are about what the '+' rotor set of the default RotorLimits can add to or take
        from hover on each axis (docs/tracking.md).
    anti_windup : bool
        Conditional integration: while an axis is saturated and its error would drive it
        further into saturation, its error integral is held. Needs ``torque_limits``.
    """

    w1: float = 0.05
    w2: float = 0.5
    w3: float = 5.0
    wu: float = 0.7
    Ixx: float = 0.004
    Iyy: float = 0.004
    Izz: float = 0.0084
    ref_filter_omega: float = 20.0
    ref_filter_zeta: float = 1.0
    torque_limits: bool = False
    tau_max: tuple[float, float, float] = (0.7, 0.7, 0.1)
    anti_windup: bool = False

    def validate(self) -> HinfParameters:
        """``self`` if the weights, inertias and filter parameters and the three bounds of
        tau_max are finite and > 0 and anti_windup is only set with torque_limits;
        otherwise a ParameterError naming the first bad parameter."""
        for name in ("w1", "w2", "w3", "wu", "Ixx", "Iyy", "Izz", "ref_filter_omega",
                     "ref_filter_zeta"):
            _positive(name, getattr(self, name))
        _require(len(self.tau_max) == 3, "tau_max", "3 bounds (roll, pitch, yaw)", self.tau_max)
        for name, value in zip(("tau_max_phi", "tau_max_theta", "tau_max_psi"), self.tau_max):
            _positive(name, value)
        _require(self.torque_limits or not self.anti_windup, "anti_windup",
                 "used with torque_limits = true (it acts while the command is saturated)",
                 self.anti_windup)
        return self

    @property
    def reference_delay(self) -> float:
        """Low-frequency delay 2ζ_f/ω_f of the reference filter (s): its phase is
        −2ζ_f ω/ω_f + O(ω³), i.e. a delay of 2ζ_f/ω_f for slow references."""
        return 2.0 * self.ref_filter_zeta / self.ref_filter_omega

    @property
    def kd(self) -> float:
        """Scalar damping gain k_d = √(ω₂² + 2ω₁ω₃)/ω₁ of eq. 41 (1/s); with k_i, the roots
        of s² + k_d s + k_i are poles of the linearised attitude loop."""
        return math.sqrt(self.w2**2 + 2.0 * self.w1 * self.w3) / self.w1

    @property
    def ki(self) -> float:
        """Scalar stiffness gain k_i = ω₃/ω₁ of eq. 41 (1/s²)."""
        return self.w3 / self.w1


@dataclass(frozen=True)
class DisturbanceStep:
    """A persistent step of one plant disturbance input from ``time`` on.

    Attributes
    ----------
    time : float
        Instant the step is applied (s).
    channel : str
        One of ``dist_fx``, ``dist_fy``, ``dist_fz`` (N, inertial frame),
        ``dist_tau_phi``, ``dist_tau_theta``, ``dist_tau_psi`` (N·m, generalised moments), or
        ``rotor_efficiency_1`` … ``_4`` (a rotor fault in the plant's rotor mode).
    value : float
        New value of the channel (N, N·m, or the efficiency in [0, 1]).
    """

    time: float
    channel: str
    value: float


DISTURBANCE_CHANNELS = ("dist_fx", "dist_fy", "dist_fz",
                        "dist_tau_phi", "dist_tau_theta", "dist_tau_psi")
#: Rotor faults: the fraction of its commanded thrust each rotor delivers (rotor mode only).
ROTOR_EFFICIENCY_CHANNELS = tuple(f"rotor_efficiency_{i}" for i in range(1, 5))


def paper_disturbances() -> tuple[DisturbanceStep, ...]:
    """The persistent moment steps of the paper's §5.

    The paper writes A_r = 0.5 N·m at 5 s, A_p = 1 N·m at 15 s, A_q = 1 N·m at 25 s. We read
    p, q, r as the body-rate names of roll, pitch and yaw (eq. 4), so A_p acts on roll,
    A_q on pitch and A_r on yaw.
    """
    return (
        DisturbanceStep(5.0, "dist_tau_psi", 0.5),
        DisturbanceStep(15.0, "dist_tau_phi", 1.0),
        DisturbanceStep(25.0, "dist_tau_theta", 1.0),
    )


def enhanced_esspc_parameters() -> ESSPCParameters:
    """The E-SSPC of the enhanced tracking mode (docs/tracking.md, scenarios/enhanced.toml).

    The paper's weights with T = 0.1 s and horizons of 1.4 s (N2 = Nu = 14), the horizontal
    feed-forward taken 0.1 s ahead (the delay 2ζ_f/ω_f of the paper's H∞ reference filter)
    and the disturbance observer with τ = 0.3 s.
    """
    return ESSPCParameters(sample_time=0.1, N2_z=14, Nu_z=14, N2_xy=14, Nu_xy=14,
                           feedforward_lead=0.1, disturbance_observer=True,
                           observer_time_constant=0.3)


@dataclass(frozen=True)
class InitialState:
    """Initial plant state (paper §5: position (0, 0, 0.5) m, angles (0, 0, 0.5) rad).

    Velocities are in the inertial frame (m/s), angle rates are Euler-angle rates (rad/s).

    Attributes
    ----------
    x, y, z : float
        Position of the centre of mass in the inertial frame (m).
    vx, vy, vz : float
        Velocity in the inertial frame (m/s).
    phi, theta, psi : float
        Roll, pitch and yaw angles (rad).
    dphi, dtheta, dpsi : float
        Euler-angle rates φ̇, θ̇, ψ̇ (rad/s).
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.5
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.5
    dphi: float = 0.0
    dtheta: float = 0.0
    dpsi: float = 0.0

    def as_tuple(self) -> tuple[float, ...]:
        """The 12 values in the order of :data:`STATE_NAMES` (the plant's state vector)."""
        return tuple(getattr(self, name) for name in STATE_NAMES)


STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")

__all__ = [
    "DISTURBANCE_CHANNELS", "MAX_HORIZON", "ROTOR_EFFICIENCY_CHANNELS", "STATE_NAMES",
    "DisturbanceStep", "ESSPCParameters", "HinfParameters", "InitialState", "ParameterError",
    "QuadrotorParameters", "RotorLimits", "enhanced_esspc_parameters", "paper_disturbances",
]
