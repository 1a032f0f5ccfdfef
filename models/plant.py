"""Quadrotor plant: the Lagrange–Euler model of the paper (eqs. 1–17).

State (12): inertial position (x, y, z) in m, inertial velocity (vx, vy, vz) in m/s,
Z-Y-X Euler angles η = (φ, θ, ψ) in rad and their rates η̇ in rad/s.

Inputs: total thrust U1 (N) along the body z axis, generalised moments τ_η = (τ_φ, τ_θ, τ_ψ)
(N·m, the right-hand side of eq. 16), disturbance forces A = (A_x, A_y, A_z) in the inertial
frame (N, eq. 15) and disturbance moments τ_ηd (N·m), added to τ_η as in §4.2.

Translational dynamics are eq. 15; rotational dynamics are eq. 17,
η̈ = M(η)⁻¹ (τ_η + τ_ηd − C(η, η̇) η̇).

An optional rotor-level mode (off by default, as in the paper) turns the commanded (U1, τ_η)
into four rotor thrusts through the inverse mixer, clips them to the rotor limits, scales them
by a per-rotor efficiency (fault injection) and applies the resulting body wrench.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import cos, sin

from .parameters import (
    STATE_NAMES,
    InitialState,
    ParameterError,
    QuadrotorParameters,
    RotorLimits,
)
from .rigid_body import coriolis_matrix, inertia_matrix, solve_symmetric3

State = tuple[float, ...]

#: Smallest RK4 step (s) the plant accepts: 1000 sub-steps per millisecond of simulated time
#: (a run of the paper then takes minutes, not years).
MIN_INTERNAL_STEP = 1e-6


@dataclass(frozen=True)
class RotorAllocation:
    """Result of the rotor-level mixer for one step.

    Attributes
    ----------
    thrusts : tuple of 4 floats
        Applied rotor thrusts after limits and efficiency (N).
    saturated : bool
        True if any commanded thrust was outside the limits.
    U1 : float
        Applied total thrust (N).
    body_torque : tuple of 3 floats
        Applied body-frame moment (N·m).
    """

    thrusts: tuple[float, float, float, float]
    saturated: bool
    U1: float
    body_torque: tuple[float, float, float]


class RotorMixer:
    """'+'-configuration mixer between (U1, body moments) and four rotor thrusts.

    Parameters
    ----------
    arm_length : float
        Distance from the centre of mass to each rotor axis, l (m).
    limits : RotorLimits
        Thrust bounds and yaw-moment coefficient.
    efficiency : tuple of 4 floats
        Fraction of the commanded thrust each rotor delivers (1 healthy, 0 lost).
    """

    def __init__(self, arm_length: float, limits: RotorLimits,
                 efficiency: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)):
        self.arm_length = arm_length
        self.limits = limits.validate()
        if len(efficiency) != 4 or not all(0.0 <= e <= 1.0 for e in efficiency):
            raise ParameterError(
                f"parameter 'rotor_efficiency' must be 4 values in [0, 1], got {efficiency!r}")
        self.efficiency = tuple(float(e) for e in efficiency)

    def thrusts_for(self, U1: float, tx: float, ty: float, tz: float) -> tuple[float, ...]:
        """Unlimited rotor thrusts (N) producing U1 (N) and body moments (N·m).

        The inverse of U1 = Σ f_i, τ_x = l (f2 − f4), τ_y = l (f3 − f1),
        τ_z = k (f1 − f2 + f3 − f4) (l the arm length, k the yaw coefficient), before limits
        and efficiency.

        Parameters
        ----------
        U1 : float
            Total thrust along the body z axis (N).
        tx, ty, tz : float
            Body-frame roll, pitch and yaw moments τ_x, τ_y, τ_z (N·m).

        Returns
        -------
        tuple of 4 floats
            Thrusts f1 … f4 of rotors 1 to 4 (N), possibly outside the rotor limits.
        """
        l, k = self.arm_length, self.limits.yaw_coefficient
        # U1 = Σf, tx = l(f2 - f4), ty = l(f3 - f1), tz = k(f1 - f2 + f3 - f4)
        return (0.25 * U1 - 0.5 * ty / l + 0.25 * tz / k,
                0.25 * U1 + 0.5 * tx / l - 0.25 * tz / k,
                0.25 * U1 + 0.5 * ty / l + 0.25 * tz / k,
                0.25 * U1 - 0.5 * tx / l - 0.25 * tz / k)

    def allocate(self, U1: float, tx: float, ty: float, tz: float) -> RotorAllocation:
        """The wrench the rotors actually apply for a commanded thrust and body moments.

        The thrusts of :meth:`thrusts_for` are clipped to [thrust_min, thrust_max], scaled
        by each rotor's efficiency, and mapped back to a total thrust and a body moment.

        Parameters
        ----------
        U1 : float
            Commanded total thrust along the body z axis (N).
        tx, ty, tz : float
            Commanded body-frame roll, pitch and yaw moments τ_x, τ_y, τ_z (N·m).

        Returns
        -------
        RotorAllocation
            Applied rotor thrusts, whether a limit was hit, and the applied U1 and body
            moment.
        """
        lo, hi = self.limits.thrust_min, self.limits.thrust_max
        wanted = self.thrusts_for(U1, tx, ty, tz)
        saturated = any(f < lo or f > hi for f in wanted)
        f1, f2, f3, f4 = (min(max(f, lo), hi) * e for f, e in zip(wanted, self.efficiency))
        l, k = self.arm_length, self.limits.yaw_coefficient
        return RotorAllocation((f1, f2, f3, f4), saturated, f1 + f2 + f3 + f4,
                               (l * (f2 - f4), l * (f3 - f1), k * (f1 - f2 + f3 - f4)))


class QuadrotorPlant:
    """The quadrotor of the paper, integrated with fixed-step RK4.

    Parameters
    ----------
    params : QuadrotorParameters
        The *true* vehicle (mass, gravity, arm length, inertia).
    initial_state : InitialState
        State at t = 0.
    internal_step : float
        Largest RK4 step (s), at least :data:`MIN_INTERNAL_STEP`. A call ``step(h)`` takes
        ceil(h / internal_step) equal RK4 sub-steps, so results do not depend on how h
        relates to the internal step.
    rotor_limits : RotorLimits or None
        Enables the rotor-level mode when given (off by default, as in the paper).
    rotor_efficiency : tuple of 4 floats
        Per-rotor thrust efficiency in rotor mode (fault injection).
    """

    def __init__(self, params: QuadrotorParameters = QuadrotorParameters(),
                 initial_state: InitialState = InitialState(), internal_step: float = 1e-3,
                 rotor_limits: RotorLimits | None = None,
                 rotor_efficiency: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)):
        self.params = params.validate()
        if not (math.isfinite(internal_step) and internal_step >= MIN_INTERNAL_STEP):
            raise ParameterError(
                f"parameter 'internal_step' must be a finite number >= {MIN_INTERNAL_STEP:g} s,"
                f" got {internal_step!r}")
        self.internal_step = internal_step
        self.mixer = (RotorMixer(params.l, rotor_limits, rotor_efficiency)
                      if rotor_limits is not None else None)
        self.state: State = tuple(float(v) for v in initial_state.as_tuple())
        self.time = 0.0
        self.last_allocation: RotorAllocation | None = None

    # -- dynamics -----------------------------------------------------------------------
    def derivatives(self, s: State, U1: float, torque: tuple[float, float, float],
                    force: tuple[float, float, float], body_torque: bool = False) -> State:
        """ṡ for state ``s`` (see module docstring).

        Parameters
        ----------
        s : tuple of 12 floats
            State.
        U1 : float
            Thrust (N).
        torque : tuple of 3 floats
            Total moment (N·m): generalised τ_η, or body-frame moment if ``body_torque``.
        force : tuple of 3 floats
            Disturbance force in the inertial frame (N).
        body_torque : bool
            Interpret ``torque`` as a body-frame moment, mapped by τ_η = Wᵀ τ_body.
        """
        p = self.params
        _, _, _, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi = s
        sp, cp, st, ct, ss, cs = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
        inv_m = 1.0 / p.m
        ax = ((cs * st * cp + ss * sp) * U1 + force[0]) * inv_m
        ay = ((ss * st * cp - cs * sp) * U1 + force[1]) * inv_m
        az = -p.g + (ct * cp * U1 + force[2]) * inv_m
        t1, t2, t3 = torque
        if body_torque:  # τ_η = Wᵀ τ_body
            t1, t2, t3 = t1, cp * t2 - sp * t3, -st * t1 + sp * ct * t2 + cp * ct * t3
        M = inertia_matrix(phi, theta, p.Ixx, p.Iyy, p.Izz)
        C = coriolis_matrix(phi, theta, dphi, dtheta, dpsi, p.Ixx, p.Iyy, p.Izz)
        rhs = (t1 - (C[0][1] * dtheta + C[0][2] * dpsi),
               t2 - (C[1][0] * dphi + C[1][1] * dtheta + C[1][2] * dpsi),
               t3 - (C[2][0] * dphi + C[2][1] * dtheta + C[2][2] * dpsi))
        ddphi, ddtheta, ddpsi = solve_symmetric3(M, rhs)
        return (vx, vy, vz, ax, ay, az, dphi, dtheta, dpsi, ddphi, ddtheta, ddpsi)

    def set_rotor_efficiency(self, efficiency: tuple[float, float, float, float]) -> None:
        """Replace the rotors' thrust efficiencies (a rotor fault) in rotor mode, keeping the
        mixer's arm length and limits.

        Parameters
        ----------
        efficiency : 4 floats
            Thrust efficiency of rotors 1–4, in [0, 1].
        """
        self.mixer = RotorMixer(self.mixer.arm_length, self.mixer.limits, efficiency)

    def step(self, h: float, U1: float, tau: tuple[float, float, float],
             dist_force: tuple[float, float, float] = (0.0, 0.0, 0.0),
             dist_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> State:
        """Integrate over [t, t + h] with all inputs held; returns the new state.

        Parameters
        ----------
        h : float
            Step (s), > 0.
        U1 : float
            Commanded thrust (N).
        tau : tuple of 3 floats
            Commanded generalised moments τ_η (N·m).
        dist_force : tuple of 3 floats
            Disturbance forces A_x, A_y, A_z in the inertial frame (N).
        dist_torque : tuple of 3 floats
            Disturbance moments added to τ_η (N·m).
        """
        if self.mixer is None:
            torque = (tau[0] + dist_torque[0], tau[1] + dist_torque[1], tau[2] + dist_torque[2])
            body = False
        else:
            # The rotors hold their thrusts over the step; the allocation uses the attitude
            # at the start of the step to turn the commanded τ_η into a body moment.
            phi, theta = self.state[6], self.state[7]
            tx, ty, tz = generalised_to_body(phi, theta, tau)
            alloc = self.mixer.allocate(U1, tx, ty, tz)
            self.last_allocation = alloc
            U1 = alloc.U1
            dx, dy, dz = generalised_to_body(phi, theta, dist_torque)
            bt = alloc.body_torque
            torque = (bt[0] + dx, bt[1] + dy, bt[2] + dz)
            body = True
        n = max(1, math.ceil(h / self.internal_step - 1e-9))
        dt = h / n
        s = self.state
        f = self.derivatives
        for _ in range(n):
            k1 = f(s, U1, torque, dist_force, body)
            s2 = tuple(a + 0.5 * dt * b for a, b in zip(s, k1))
            k2 = f(s2, U1, torque, dist_force, body)
            s3 = tuple(a + 0.5 * dt * b for a, b in zip(s, k2))
            k3 = f(s3, U1, torque, dist_force, body)
            s4 = tuple(a + dt * b for a, b in zip(s, k3))
            k4 = f(s4, U1, torque, dist_force, body)
            s = tuple(a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))
        self.state = s
        self.time += h
        return s

    def io_stepper(self, values, inputs: int, outputs: int, thrusts: int):
        """A function ``advance(h) -> bool`` that steps the plant on a flat float buffer.

        ``advance(h)`` reads the 10 inputs U1, τ_η (3), dist_force (3), dist_torque (3) from
        ``values[inputs:inputs + 10]``, calls :meth:`step`, and writes the 12 states to
        ``values[outputs:outputs + 12]`` and, in rotor mode, the applied rotor thrusts to
        ``values[thrusts:thrusts + 4]``. It returns False, writing nothing, when the state
        became non-finite.

        Parameters
        ----------
        values : ctypes array of c_double
            The buffer (the FMU's variable values, indexed by value reference).
        inputs, outputs, thrusts : int
            Offsets of the inputs, the states and the thrusts in it.
        """
        def advance(h: float) -> bool:
            U1, t1, t2, t3, fx, fy, fz, d1, d2, d3 = values[inputs:inputs + 10]
            state = self.step(h, U1, (t1, t2, t3), (fx, fy, fz), (d1, d2, d3))
            if not all(v - v == 0.0 for v in state):  # 0 for finite v, NaN otherwise
                return False
            values[outputs:outputs + 12] = state
            allocation = self.last_allocation
            if allocation is not None:
                values[thrusts:thrusts + 4] = allocation.thrusts
            return True

        return advance

    # -- convenience --------------------------------------------------------------------
    def outputs(self) -> dict[str, float]:
        """The state as a dict from the plant FMU's output names (:data:`~.parameters.STATE_NAMES`,
        docs/fmus.md) to their values (m, m/s, rad, rad/s)."""
        return dict(zip(STATE_NAMES, self.state))

    def energy(self) -> float:
        """Total mechanical energy ½m|v|² + ½η̇ᵀMη̇ + m g z (J)."""
        p = self.params
        _, _, z, vx, vy, vz, phi, theta, _, dphi, dtheta, dpsi = self.state
        M = inertia_matrix(phi, theta, p.Ixx, p.Iyy, p.Izz)
        w = (dphi, dtheta, dpsi)
        rot = sum(w[i] * M[i][j] * w[j] for i in range(3) for j in range(3))
        return 0.5 * p.m * (vx * vx + vy * vy + vz * vz) + 0.5 * rot + p.m * p.g * z


def generalised_to_body(phi: float, theta: float,
                         tau: tuple[float, float, float]) -> tuple[float, float, float]:
    """τ_body = W⁻ᵀ τ_η (the inverse of τ_η = Wᵀ τ_body); singular at θ = ±π/2.

    Parameters
    ----------
    phi, theta : float
        Roll angle φ and pitch angle θ (rad) at which W(η) is taken.
    tau : 3 floats
        Generalised moments τ_η = (τ_φ, τ_θ, τ_ψ) (N·m, the right-hand side of eq. 16).

    Returns
    -------
    tuple of 3 floats
        The body-frame moment (τ_x, τ_y, τ_z) (N·m) with the same power,
        τ_bodyᵀ ω = τ_ηᵀ η̇.
    """
    sp, cp, st, ct = sin(phi), cos(phi), sin(theta), cos(theta)
    t1, t2, t3 = tau
    # Wᵀ = [[1, 0, 0], [0, cφ, -sφ], [-sθ, sφcθ, cφcθ]]; solve Wᵀ b = τ by substitution.
    b1 = t1
    # rows 2-3: cφ b2 - sφ b3 = t2 ;  sφcθ b2 + cφcθ b3 = t3 + sθ b1
    r3 = (t3 + st * b1) / ct
    b2 = cp * t2 + sp * r3
    b3 = -sp * t2 + cp * r3
    return (b1, b2, b3)
