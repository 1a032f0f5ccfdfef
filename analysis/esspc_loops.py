"""Linear analysis of the E-SSPC error loops (paper eqs. 21–27) with python-control.

The two error models of :mod:`quadcosim.models.esspc` are discrete, dt = T:

* height: x̃_z = (z − z_d, ż − ż_d), input Ũ1 (N), parameters φ, θ;
* x–y: x̃_xy = (x − x_d, ẋ − ẋ_d, y − y_d, ẏ − ẏ_d), inputs (ũ_x, ũ_y), parameter U1.

The unconstrained receding-horizon law with zero error targets is the linear state feedback
ũ(k) = −K x̃(k) (:func:`quadcosim.models.esspc.first_move_gain`); the applied input is
u = u_ref + ũ, i.e. a unit feed-forward of the virtual vehicle's input. "Frozen-time"
analysis treats the time-varying parameters (U1, φ, θ) as constant at each instant.

Conventions: poles are z-plane numbers; a *continuous rate* of a discrete pole z is
ln|z|/T (1/s, negative when stable); the *dominant* pole is the one of largest |z|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from quadcosim.models.esspc import (
    first_move_gain,
    height_error_model,
    prediction_matrices,
    stacked_weights,
    xy_error_model,
)
from quadcosim.models.parameters import ESSPCParameters

from .margins import (
    GAIN_SCAN_LIMIT,
    Value,
    gain_margin_values,
    instability,
    phase_margin_values,
    undefined_margins,
)

#: Names of the two E-SSPC loops, as used in the report and its JSON.
LOOPS = ("height", "xy")

#: The figures of ``control.step_info``, in its order.
STEP_INFO_KEYS = ("RiseTime", "SettlingTime", "SettlingMin", "SettlingMax", "Overshoot",
                  "Undershoot", "Peak", "PeakTime", "SteadyStateValue")

#: Most samples of the step response simulated when python-control's own time span is too
#: short for a slow loop (its step_info then fails or leaves a figure NaN): enough for the
#: response of any loop with ρ < 1 − MARGINAL_RADIUS to decay to 0.1 %.
STEP_SAMPLES_LIMIT = 700_000


@dataclass(frozen=True)
class OperatingPoint:
    """Frozen values of the error models' time-varying parameters.

    Attributes
    ----------
    U1 : float
        Thrust (N), the parameter of the x–y model; > 0.
    phi, theta, psi : float
        Roll, pitch, yaw (rad). φ and θ enter the height model through cos φ cos θ;
        ψ enters only eq. 19's inversion, not the error models.
    """

    U1: float
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0


def hover_point(params: ESSPCParameters = ESSPCParameters()) -> OperatingPoint:
    """Level hover of the controller's nominal vehicle: U1 = m g, all angles zero.

    Parameters
    ----------
    params : ESSPCParameters
        Supplies the nominal mass m (kg) and gravity g (m/s²); the paper's by default.
    """
    return OperatingPoint(U1=params.m * params.g)


def error_model(loop: str, params: ESSPCParameters, point: OperatingPoint,
                sample_time: float | None = None) -> control.StateSpace:
    """The error model of ``loop`` as a discrete StateSpace (dt = T, outputs = full state).

    Parameters
    ----------
    loop : {"height", "xy"}
    params : ESSPCParameters
        Nominal mass and tuning.
    point : OperatingPoint
        Frozen parameters.
    sample_time : float, optional
        Overrides ``params.sample_time`` (s), for the T sweep.
    """
    T = params.sample_time if sample_time is None else sample_time
    if loop == "height":
        A, B = height_error_model(T, params.m, point.phi, point.theta)
    elif loop == "xy":
        A, B = xy_error_model(T, params.m, point.U1)
    else:
        raise ValueError(f"unknown loop {loop!r}; expected one of {LOOPS}")
    n = A.shape[0]
    return control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1])), dt=T)


def horizon_and_weights(loop: str, params: ESSPCParameters):
    """(N2, Nu, stacked Q, stacked R) of ``loop``.

    Parameters
    ----------
    loop : {"height", "xy"}
        The loop; any other value is taken as ``"xy"``.
    params : ESSPCParameters
        Horizons (samples) and diagonal weights of eq. 24.

    Returns
    -------
    N2, Nu : int
        Prediction and control horizons (samples).
    Q, R : arrays
        Block-diagonal stacked weights (:func:`quadcosim.models.esspc.stacked_weights`).
    """
    if loop == "height":
        N2, Nu = params.N2_z, params.Nu_z
        Q, R = stacked_weights(params.Qz, [params.Rz], N2, Nu)
    else:
        N2, Nu = params.N2_xy, params.Nu_xy
        Q, R = stacked_weights(params.Qxy, params.Rxy, N2, Nu)
    return N2, Nu, Q, R


def receding_horizon_gain(plant: control.StateSpace, loop: str,
                          params: ESSPCParameters) -> np.ndarray:
    """K (shape inputs × states) with ũ(k) = −K x̃(k), the unconstrained law of eq. 26/27.

    Parameters
    ----------
    plant : control.StateSpace
        The loop's discrete error model (:func:`error_model`).
    loop : {"height", "xy"}
        Which horizons and weights apply.
    params : ESSPCParameters
        Horizons and weights.
    """
    N2, Nu, Q, R = horizon_and_weights(loop, params)
    P, H = prediction_matrices(plant.A, plant.B, N2, Nu)
    return first_move_gain(P, H, Q, R, plant.B.shape[1])


def closed_loop(plant: control.StateSpace, K: np.ndarray) -> control.StateSpace:
    """x̃(k+1) = (A − B K) x̃(k), with the input as an additive disturbance at the plant input.

    Parameters
    ----------
    plant : control.StateSpace
        Discrete error model (A, B, C = I, D = 0).
    K : array of shape (inputs, states)
        State-feedback gain (:func:`receding_horizon_gain`).

    Returns
    -------
    control.StateSpace
        A − B K with the plant's B, C, D and sample time.
    """
    return control.ss(plant.A - plant.B @ K, plant.B, plant.C, plant.D, dt=plant.dt)


def spectral_radius(matrix: np.ndarray) -> float:
    """Largest eigenvalue modulus of a square matrix (dimensionless).

    Parameters
    ----------
    matrix : array of shape (n, n)
        E.g. a closed-loop transition matrix A − B K.
    """
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def closed_loop_spectral_radius(loop: str, params: ESSPCParameters, point: OperatingPoint,
                                sample_time: float | None = None) -> float:
    """Spectral radius of A − B K for ``loop`` at ``point`` (< 1 ⇔ stable).

    Parameters
    ----------
    loop : {"height", "xy"}
    params : ESSPCParameters
        Nominal mass and tuning.
    point : OperatingPoint
        Frozen parameters (U1 in N, angles in rad).
    sample_time : float, optional
        Overrides ``params.sample_time`` (s).
    """
    plant = error_model(loop, params, point, sample_time)
    K = receding_horizon_gain(plant, loop, params)
    return spectral_radius(plant.A - plant.B @ K)


def dominant_rate(loop: str, params: ESSPCParameters, point: OperatingPoint,
                  sample_time: float) -> float:
    """Continuous rate ln ρ / T (1/s) of the dominant closed-loop pole; negative = decaying.

    Parameters
    ----------
    loop : {"height", "xy"}
    params : ESSPCParameters
        Nominal mass and tuning (its own sample time is not used).
    point : OperatingPoint
        Frozen parameters.
    sample_time : float
        Sample time T of the error model and of the rate (s).
    """
    return math.log(closed_loop_spectral_radius(loop, params, point, sample_time)) / sample_time


def _loop_transfer_at_input(plant: control.StateSpace, K: np.ndarray,
                            channel: int) -> control.StateSpace:
    """L_i(z) = K_i (zI − A_i)⁻¹ B_i: loop ``channel`` broken at the plant input, the other
    input channels closed (loop-at-a-time margins)."""
    A, B = plant.A, plant.B
    others = [j for j in range(B.shape[1]) if j != channel]
    A_other = A - B[:, others] @ K[others] if others else A
    return control.ss(A_other, B[:, [channel]], K[[channel]], 0.0, dt=plant.dt)


def stable_gain_interval(radius, k_max: float = GAIN_SCAN_LIMIT) -> tuple[float, float]:
    """Range (k_low, k_high) around k = 1 of a loop gain k with ``radius(k)`` < 1, found by a
    geometric scan and bisection; ``radius(k)`` is the closed loop's spectral radius with the
    gain k inserted in the loop. k_low = 0 means any reduction is tolerated; k_high = inf means
    no upper limit up to ``k_max``.

    Parameters
    ----------
    radius : callable float -> float
        k ↦ spectral radius of the closed loop with the gain k; assumed < 1 at k = 1.
    k_max : float
        Largest gain scanned (dimensionless); the lower scan goes down to 10⁻⁶.

    Returns
    -------
    k_low, k_high : float
        The stable gains nearest to the instability edges below and above 1 (each after 60
        bisections of the bracketing scan interval).
    """
    def edge(stable_k: float, unstable_k: float) -> float:
        for _ in range(60):
            mid = math.sqrt(stable_k * unstable_k) if stable_k > 0 else 0.5 * unstable_k
            if radius(mid) < 1.0:
                stable_k = mid
            else:
                unstable_k = mid
        return stable_k

    grid = np.geomspace(1.0, k_max, 200)
    upper = math.inf
    for a, b in zip(grid[:-1], grid[1:]):
        if radius(b) >= 1.0:
            upper = edge(a, b)
            break
    grid = np.geomspace(1.0, 1e-6, 100)
    lower = 0.0
    for a, b in zip(grid[:-1], grid[1:]):
        if radius(b) >= 1.0 - 1e-12:
            lower = edge(a, b)
            break
    return lower, upper


def gain_margin_interval(plant: control.StateSpace, K: np.ndarray, channel: int,
                         k_max: float = GAIN_SCAN_LIMIT) -> tuple[float, float]:
    """Range (k_low, k_high) of a gain k in loop ``channel`` (others closed) that keeps
    A − B diag(…, k, …) K stable (:func:`stable_gain_interval`).

    ``control.stability_margins`` is not used for the gain margin because the error models
    are double integrators: the phase is −180° at z = 1 (a spurious crossover with an
    infinite loop gain) and the real crossover of the discrete loop can sit exactly at the
    Nyquist frequency (z = −1), which it may miss.

    Parameters
    ----------
    plant : control.StateSpace
        Discrete error model.
    K : array of shape (inputs, states)
        State-feedback gain.
    channel : int
        Index of the input channel whose gain is varied.
    k_max : float
        Largest gain scanned (dimensionless).
    """
    def radius(k: float) -> float:
        scale = np.ones(K.shape[0])
        scale[channel] = k
        return spectral_radius(plant.A - plant.B @ (scale[:, None] * K))

    return stable_gain_interval(radius, k_max)


def _step_info_of_position(plant: control.StateSpace, K: np.ndarray,
                           unstable: str | None) -> dict:
    """step_info of the position for a unit step of the reference position of channel 0.

    The error feedback u = −K (x − x_r) with x_r = (1, 0, …) and no feed-forward (a step
    has no finite reference acceleration): x(k+1) = (A − BK) x + B K x_r. Each figure is a
    Value: all undefined for a loop that is not asymptotically stable (``unstable``, the
    reason), one undefined if the response does not reach it within
    :data:`STEP_SAMPLES_LIMIT` samples.
    """
    n = plant.A.shape[0]
    x_r = np.zeros((n, 1))
    x_r[0, 0] = 1.0
    sys = control.ss(plant.A - plant.B @ K, plant.B @ K @ x_r, np.eye(n)[[0]], 0.0,
                     dt=plant.dt)
    response = control.step_response(sys, T=np.arange(0, 400) * plant.dt)
    out = {"time": np.asarray(response.time), "position": np.asarray(response.outputs).ravel()}
    if unstable is not None:
        out["info"] = {k: Value.none(unstable) for k in STEP_INFO_KEYS}
        return out
    try:
        info = control.step_info(sys)
    except IndexError:  # python-control's time span ends before a slow loop rises
        info = None
    samples = None
    if info is None or not all(math.isfinite(info[k]) for k in STEP_INFO_KEYS):
        # the span the dominant pole needs to decay to 0.1 %
        decay = -math.log(max(spectral_radius(sys.A), 1e-300))
        samples = min(STEP_SAMPLES_LIMIT, math.ceil(-math.log(1e-3) / decay))
        position = _long_step_response(sys.A, sys.B[:, 0], sys.C[0], samples + 1)
        try:
            info = control.step_info(position, T=np.arange(samples + 1) * plant.dt,
                                     yfinal=float(np.real(sys.dcgain())))
        except IndexError:
            info = dict.fromkeys(STEP_INFO_KEYS, math.nan)
    reason = ("not reached by the response" if samples is None else
              f"not reached within {samples} samples ({samples * plant.dt:g} s)")
    out["info"] = {k: Value.of(info[k], reason) for k in STEP_INFO_KEYS}
    return out


def _long_step_response(A: np.ndarray, b: np.ndarray, c: np.ndarray, samples: int,
                        block: int = 1000) -> np.ndarray:
    """c x_k, k = 0 … samples − 1, of x_{k+1} = A x_k + b from x_0 = 0, by blocks: with the
    first ``block`` states by recursion, each next block is A^block (x − x_∞) + x_∞ (a
    matrix product per block instead of a Python step per sample)."""
    n = A.shape[0]
    x_inf = np.linalg.solve(np.eye(n) - A, b)
    first = np.zeros((n, block))
    for k in range(1, block):
        first[:, k] = A @ first[:, k - 1] + b
    power = np.linalg.matrix_power(A, block)
    blocks, deviation = [], first - x_inf[:, None]
    for _ in range(-(-samples // block)):
        blocks.append(c @ deviation)
        deviation = power @ deviation
    return (np.concatenate(blocks) + c @ x_inf)[:samples]


def _pole_reason(pole: complex) -> str:
    """Why a discrete pole has no finite rate, natural frequency or damping ratio."""
    if abs(pole) == 0.0:
        return "pole at z = 0, ln z = −∞"
    return "pole at z = 1, ω_n = 0: no damping ratio"


@dataclass
class LoopAnalysis:
    """Everything the report states about one E-SSPC loop at one operating point.

    Attributes
    ----------
    loop : str
        "height" or "xy".
    point : OperatingPoint
    plant, closed : control.StateSpace
        Open error model and closed loop (dt = T).
    gain : array
        State feedback K (ũ = −K x̃); units N/m, N·s/m for height, 1/m, s/m for x–y.
    controllability_rank : int
    controllability_condition : float
        2-norm condition number of [B, AB, …].
    poles : array of complex
        Closed-loop poles (z-plane).
    spectral_radius : float
    natural_frequency, damping : arrays
        From ``control.damp`` (rad/s, dimensionless), one per pole.
    margins : list of dict
        Per input channel, as :class:`~quadcosim.analysis.margins.Value`: gain margin
        (dimensionless factor and dB), phase margin (deg), the gain crossover (rad/s),
        stability margin (min distance to −1); all undefined for a loop not asymptotically
        stable.
    sensitivity_peak : Value
        ‖(I + L)⁻¹‖∞ with L = K (zI − A)⁻¹ B (dimensionless), ∞ for a loop not
        asymptotically stable.
    step : dict
        ``info``: the ``step_info`` figures of a unit reference-position step as Values (s,
        m, %), and the response, ``time`` (s) and ``position`` (m).
    instability : str or None
        Why the closed loop is not asymptotically stable
        (:func:`quadcosim.analysis.margins.instability`), None if it is.
    """

    loop: str
    point: OperatingPoint
    plant: control.StateSpace
    closed: control.StateSpace
    gain: np.ndarray
    controllability_rank: int
    controllability_condition: float
    poles: np.ndarray
    spectral_radius: float
    natural_frequency: np.ndarray
    damping: np.ndarray
    margins: list
    sensitivity_peak: Value
    step: dict
    instability: str | None = None

    @property
    def loop_transfer(self) -> control.StateSpace:
        """L(z) = K (zI − A)⁻¹ B, all channels (for Bode/sigma plots)."""
        return control.ss(self.plant.A, self.plant.B, self.gain,
                          np.zeros((self.gain.shape[0], self.plant.B.shape[1])),
                          dt=self.plant.dt)

    @property
    def dominant_rate(self) -> Value:
        """ln ρ / T (1/s) of the dominant pole (undefined for ρ = 0)."""
        if self.spectral_radius == 0.0:
            return Value.none("every pole at z = 0, ln ρ = −∞")
        return Value(math.log(self.spectral_radius) / self.plant.dt)

    @property
    def fastest_natural_frequency(self) -> Value:
        """Largest finite natural frequency of the closed-loop poles (rad/s)."""
        finite = self.natural_frequency[np.isfinite(self.natural_frequency)]
        if finite.size == 0 or np.max(finite) == 0.0:
            return Value.none("no pole with a natural frequency > 0")
        return Value(float(np.max(finite)))

    def to_json(self) -> dict:
        """JSON-ready once :func:`quadcosim.analysis.margins.json_ready` writes its Values:
        the operating point, T (s), K, controllability, each pole with its modulus, rate
        (1/s), natural frequency (rad/s) and damping, the spectral radius and dominant rate,
        ``instability`` (why the loop is not asymptotically stable, null if it is), the
        margins, the sensitivity peak and the step information."""
        wn, zeta = self.natural_frequency, self.damping
        return {
            "operating_point": vars(self.point),
            "sample_time_s": self.plant.dt,
            "state_feedback_K": self.gain.tolist(),
            "feedforward": "u = u_ref + ũ (unit feed-forward of the virtual vehicle input)",
            "controllability": {"rank": self.controllability_rank,
                                "states": self.plant.A.shape[0],
                                "condition_number": self.controllability_condition},
            "poles": [{"re": float(p.real), "im": float(p.imag), "abs": float(abs(p)),
                       "rate_per_s": (Value(math.log(abs(p)) / self.plant.dt) if abs(p) > 0
                                      else Value.none(_pole_reason(p))),
                       "natural_frequency_rad_s": Value.of(w, _pole_reason(p)),
                       "damping": Value.of(d, _pole_reason(p))}
                      for p, w, d in zip(self.poles, wn, zeta)],
            "spectral_radius": self.spectral_radius,
            "dominant_rate_per_s": self.dominant_rate,
            "instability": self.instability,
            "margins": self.margins,
            "sensitivity_peak": self.sensitivity_peak,
            "step_info": self.step["info"],
        }


def analyse_loop(loop: str, params: ESSPCParameters, point: OperatingPoint) -> LoopAnalysis:
    """Full linear analysis of one E-SSPC loop at a frozen operating point.

    Parameters
    ----------
    loop : {"height", "xy"}
    params : ESSPCParameters
        Nominal mass, sample time and tuning.
    point : OperatingPoint
        Frozen parameters (U1 in N, angles in rad).

    Returns
    -------
    LoopAnalysis
        Gain, poles, controllability, loop-at-a-time margins, sensitivity peak and the
        response to a unit step of the reference position.
    """
    plant = error_model(loop, params, point)
    K = receding_horizon_gain(plant, loop, params)
    closed = closed_loop(plant, K)
    ctrb = control.ctrb(plant.A, plant.B)
    poles = np.linalg.eigvals(closed.A)
    wn, zeta, damp_poles = control.damp(closed, doprint=False)
    # control.damp orders the poles its own way; keep its order for all three arrays.
    poles = np.asarray(damp_poles)
    radius = spectral_radius(closed.A)
    unstable = instability(radius)
    margins = []
    for channel in range(plant.B.shape[1]):
        if unstable is not None:  # a margin measures the distance to instability
            margins.append({"channel": channel, **undefined_margins(unstable)})
            continue
        L = _loop_transfer_at_input(plant, K, channel)
        pm, w_gc = _phase_margin(L)
        upper, upper_db, lower = gain_margin_values(*gain_margin_interval(plant, K, channel))
        # Stability (vector) margin min |1 + L| = 1/‖S‖∞, from slycot: the discrete-time
        # 'sm' of control.stability_margins is a local numerical minimum and can miss the
        # global one (0.7916 instead of 0.7903 for the x–y loop at hover).
        S_i = control.feedback(control.ss([], [], [], [[1.0]], dt=plant.dt), L)
        sm = 1.0 / float(control.norm(S_i, p="inf", method="slycot"))
        margins.append({"channel": channel,
                        "gain_margin_upper": upper,
                        "gain_margin_upper_db": upper_db,
                        "gain_margin_lower": lower,
                        "phase_margin_deg": pm,
                        "gain_crossover_rad_s": w_gc,
                        "stability_margin": Value.of(sm, "L reaches −1")})
    p = plant.B.shape[1]
    if unstable is not None:
        sensitivity_peak = Value.unbounded(unstable)
    else:
        L_all = control.ss(plant.A, plant.B, K, np.zeros((p, p)), dt=plant.dt)
        S = control.feedback(control.ss([], [], [], np.eye(p), dt=plant.dt), L_all)
        sensitivity_peak = Value.of(control.norm(S, p="inf", method="slycot"),
                                    "a closed-loop pole on the unit circle")
    return LoopAnalysis(loop, point, plant, closed, K, int(np.linalg.matrix_rank(ctrb)),
                        float(np.linalg.cond(ctrb)), poles, radius,
                        np.asarray(wn), np.asarray(zeta), margins, sensitivity_peak,
                        _step_info_of_position(plant, K, unstable), unstable)


def _phase_margin(L: control.StateSpace) -> tuple[Value, Value]:
    """(PM in degrees, gain crossover in rad/s) of a loop-at-a-time transfer.

    ``control.stability_margins`` where it finds a crossover; where it finds none (its
    frequency-grid fallback misses the crossovers below about 0.1 rad/s at low thrust), the
    grid of :func:`quadcosim.analysis.margins.phase_margin_values` from 10⁻¹⁰ π/T decides.
    """
    _, pm, _, _, w_gc, _ = control.stability_margins(L)
    if math.isfinite(pm) and math.isfinite(w_gc):
        return Value(float(pm)), Value(float(w_gc))
    return phase_margin_values(L, points=8000, lowest=1e-10 * math.pi / L.dt)


# -- frozen-time analysis along a run and over the envelope -------------------------------

@dataclass
class FrozenTimeResult:
    """Closed-loop spectral radius of both loops at the MPC instants of a run.

    Attributes
    ----------
    time : array (s)
    U1, phi, theta : arrays (N, rad, rad)
        The frozen parameters at each instant.
    radius : dict of loop name -> array
    """

    time: np.ndarray
    U1: np.ndarray
    phi: np.ndarray
    theta: np.ndarray
    radius: dict

    def worst(self, loop: str) -> dict:
        """Largest spectral radius of ``loop`` along the run and where it occurs."""
        i = int(np.argmax(self.radius[loop]))
        return {"spectral_radius": float(self.radius[loop][i]), "time_s": float(self.time[i]),
                "U1_N": float(self.U1[i]), "phi_rad": float(self.phi[i]),
                "theta_rad": float(self.theta[i])}


def frozen_time_along_run(time: np.ndarray, columns: dict, params: ESSPCParameters,
                          start_time: float = 0.0) -> FrozenTimeResult:
    """Spectral radius of both loops at each MPC instant k·T of a recorded run.

    Parameters
    ----------
    time : array (s)
        Recorded time column.
    columns : dict
        Recorded columns; uses ``plant.phi``, ``plant.theta`` (rad) and ``mpc.U1`` (N).
    params : ESSPCParameters
        The E-SSPC of the run (T, nominal mass, tuning).
    start_time : float
        Ignore instants before this time (s), e.g. the initial transient.

    Notes
    -----
    The x–y model is evaluated at max(U1, 0.1 m g), the thrust floor the controller itself
    uses (:class:`quadcosim.models.esspc.ESSPCController`).
    """
    T = params.sample_time
    instants = np.arange(math.ceil(start_time / T - 1e-9), math.floor(time[-1] / T + 1e-9))
    instants = instants * T
    index = np.clip(np.searchsorted(time, instants - 1e-9 * T), 0, len(time) - 1)
    U1 = np.asarray(columns["mpc.U1"])[index]
    phi = np.asarray(columns["plant.phi"])[index]
    theta = np.asarray(columns["plant.theta"])[index]
    floor = 0.1 * params.m * params.g
    radius = {
        "height": np.array([closed_loop_spectral_radius(
            "height", params, OperatingPoint(1.0, a, b)) for a, b in zip(phi, theta)]),
        "xy": np.array([closed_loop_spectral_radius(
            "xy", params, OperatingPoint(max(u, floor))) for u in U1]),
    }
    return FrozenTimeResult(time[index], U1, phi, theta, radius)


@dataclass
class EnvelopeResult:
    """Spectral radius over a grid of thrust and tilt.

    Attributes
    ----------
    thrust : array (N)
    tilt : array (rad)
        Roll angle with zero pitch; the height model depends on cos φ cos θ only, so this
        covers every combined tilt.
    radius_height : array, shape (len(tilt),)
    radius_xy : array, shape (len(thrust),)
    radius_worst : array, shape (len(tilt), len(thrust))
        Larger of the two loops at each grid point.
    """

    thrust: np.ndarray
    tilt: np.ndarray
    radius_height: np.ndarray
    radius_xy: np.ndarray
    radius_worst: np.ndarray

    def worst(self) -> dict:
        """The grid point of largest spectral radius: the radius, its thrust ``U1_N`` (N),
        tilt ``tilt_rad`` (rad) and the ``loop`` that sets it."""
        i, j = np.unravel_index(int(np.argmax(self.radius_worst)), self.radius_worst.shape)
        return {"spectral_radius": float(self.radius_worst[i, j]),
                "U1_N": float(self.thrust[j]), "tilt_rad": float(self.tilt[i]),
                "loop": "height" if self.radius_height[i] >= self.radius_xy[j] else "xy"}


def envelope_grid(params: ESSPCParameters, thrust: np.ndarray,
                  tilt: np.ndarray) -> EnvelopeResult:
    """Spectral radius of both loops over thrust (N) × tilt (rad).

    Parameters
    ----------
    params : ESSPCParameters
        Nominal mass, sample time and tuning.
    thrust : array
        Values of U1 for the x–y loop (N), > 0.
    tilt : array
        Roll angles for the height loop, with zero pitch (rad).
    """
    rz = np.array([closed_loop_spectral_radius("height", params, OperatingPoint(1.0, a))
                   for a in tilt])
    rxy = np.array([closed_loop_spectral_radius("xy", params, OperatingPoint(u))
                    for u in thrust])
    return EnvelopeResult(np.asarray(thrust), np.asarray(tilt), rz, rxy,
                          np.maximum(rz[:, None], rxy[None, :]))


def sample_time_sweep(params: ESSPCParameters, point: OperatingPoint,
                      sample_times: np.ndarray) -> dict:
    """Dominant continuous rate ln ρ / T (1/s) of both loops for each sample time T (s).

    Parameters
    ----------
    params : ESSPCParameters
        Nominal mass and tuning (horizons in samples, so the horizons in seconds scale
        with T).
    point : OperatingPoint
        Frozen parameters.
    sample_times : array
        The sample times T (s).

    Returns
    -------
    dict of str to array
        Loop name (``height``, ``xy``) → rate for each T (1/s).
    """
    return {loop: np.array([dominant_rate(loop, params, point, T) for T in sample_times])
            for loop in LOOPS}
