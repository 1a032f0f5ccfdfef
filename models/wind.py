"""Wind on the vehicle: mean wind + Dryden turbulence + a 1-cosine gust, and the drag it causes.

Wind velocity in the inertial frame (m/s), at the sample instants t_k = k·h:

    w(t_k) = w_mean + R_t (u_g, v_g, w_g)(t_k) + gust(t_k)

* **Turbulence** (MIL-F-8785C §3.7.2.2, the Dryden forms as MIL-HDBK-1797 writes them as
  filters): with V the speed at which the frozen turbulence field is carried past the vehicle
  (Taylor's hypothesis) and τ = L/V,

      H_u(s) = σ_u √(2 L_u/(π V)) / (1 + τ_u s)
      H_v(s) = σ_v √(L_v/(π V)) (1 + √3 τ_v s) / (1 + τ_v s)²      (H_w: the same with L_w, σ_w)

  driven by independent white noises of intensity π (E[η(t)η(s)] = π δ(t − s)), so that the
  one-sided spectra are Φ_u(ω) = σ_u² (2 L_u/(π V)) / (1 + (L_u ω/V)²) and
  Φ_v(ω) = σ_v² (L_v/(π V)) (1 + 3 (L_v ω/V)²) / (1 + (L_v ω/V)²)², with ∫₀^∞ Φ dω = σ².
  Each filter is sampled *exactly* (:mod:`quadcosim.models.discretise`: Φ = e^{Ah}, noise
  covariance by Van Loan's method) and starts in its stationary distribution, so the samples
  have exactly the Dryden process's joint distribution; the value is held over the step.
  u_g is along the horizontal mean wind, v_g horizontal to its left (z × u), w_g up; with no
  horizontal mean wind, u_g is along x.
* **Random numbers**: numpy's PCG64 bit generator seeded with ``seed`` (its raw stream is
  stable across numpy versions) and the Box–Muller transform, so a seed gives the same wind
  on every machine.
* **Gust** (the "1-cosine" shape of MIL-F-8785C §3.7.3 and CS-25.341, in time):
  gust(t) = (A/2)(1 − cos(2π (t − t₀)/D)) for t₀ ≤ t ≤ t₀ + D, else 0, with peak A (m/s,
  per inertial axis) at t₀ + D/2.
* **Drag** on the vehicle, airspeed v_a = w − v (inertial, m/s):
  F_i = c_i v_a,i + ½ ρ (C_D A)_i |v_a| v_a,i (N, inertial axes i = x, y, z): a linear
  (rotor-drag) term and a quadratic bluff-body term with per-axis drag areas, taken in the
  inertial frame (small tilt). No moments are modelled (see docs/tracking.md).

:func:`low_altitude_turbulence` gives σ and L of MIL-F-8785C's low-altitude model from the
altitude and the wind speed at 20 ft.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .discretise import discrete_noise, stationary_covariance
from .fixed_order import matvec, symmetric_eigen
from .parameters import ParameterError, _positive, _require

FEET = 0.3048  # m per ft
NOISE_INTENSITY = math.pi  # of the white noise driving the Dryden filters (one-sided PSD 1)


@dataclass(frozen=True)
class WindParameters:
    """Wind model parameters (SI units).

    Attributes
    ----------
    mean : 3 floats
        Mean wind in the inertial frame (m/s).
    sigma : 3 floats
        Turbulence intensities σ_u, σ_v, σ_w (m/s); 0 switches a component off.
    scale_length : 3 floats
        Scale lengths L_u, L_v, L_w (m).
    airspeed : float
        Speed V at which the frozen turbulence passes the vehicle (m/s), > 0; for a hovering
        or slow vehicle, the mean wind speed.
    seed : int
        Seed of the random numbers (≥ 0).
    gust_start, gust_duration : float
        t₀ and D of the 1-cosine gust (s).
    gust_amplitude : 3 floats
        Peak A of the gust per inertial axis (m/s); 0 switches it off.
    air_density : float
        ρ (kg/m³); 1.225 is the ISA sea-level value.
    drag_area : 3 floats
        C_D·A per inertial axis (m²) of the quadratic drag.
    linear_drag : 3 floats
        c per inertial axis (N·s/m) of the linear drag.
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale_length: tuple[float, float, float] = (10.0, 10.0, 3.0)
    airspeed: float = 1.0
    seed: int = 0
    gust_start: float = 0.0
    gust_duration: float = 1.0
    gust_amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    air_density: float = 1.225
    drag_area: tuple[float, float, float] = (0.04, 0.04, 0.06)
    linear_drag: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self) -> WindParameters:
        """``self`` if every field is in its range, otherwise a ParameterError naming the
        first bad parameter (by its FMU name): three finite values per vector, σ, drag areas
        and linear drag ≥ 0, scale lengths, airspeed, gust duration and air density > 0, an
        integer seed ≥ 0 and a finite gust start."""
        names = {"mean": ("mean_wind_x", "mean_wind_y", "mean_wind_z"),
                 "sigma": ("sigma_u", "sigma_v", "sigma_w"),
                 "scale_length": ("scale_length_u", "scale_length_v", "scale_length_w"),
                 "gust_amplitude": ("gust_x", "gust_y", "gust_z"),
                 "drag_area": ("drag_area_x", "drag_area_y", "drag_area_z"),
                 "linear_drag": ("linear_drag_x", "linear_drag_y", "linear_drag_z")}
        for field, labels in names.items():
            values = getattr(self, field)
            _require(len(values) == 3, field, "3 values", values)
            for label, value in zip(labels, values):
                _require(math.isfinite(value), label, "finite", value)
                if field in ("sigma", "drag_area", "linear_drag"):
                    _require(value >= 0.0, label, "a finite number >= 0", value)
                if field == "scale_length":
                    _positive(label, value)
        _positive("turbulence_airspeed", self.airspeed)
        _require(isinstance(self.seed, int) and self.seed >= 0, "seed", "an integer >= 0",
                 self.seed)
        _require(math.isfinite(self.gust_start), "gust_start", "finite", self.gust_start)
        _positive("gust_duration", self.gust_duration)
        _positive("air_density", self.air_density)
        return self


def low_altitude_turbulence(altitude: float, wind_at_20ft: float) -> dict:
    """σ and L of MIL-F-8785C's low-altitude Dryden model (§3.7.2.3), SI in and out.

    With h the altitude in ft (taken as at least 10 ft, the lowest altitude the model covers)
    and W20 the wind speed at 20 ft: L_w = h, L_u = L_v = h/(0.177 + 0.000823 h)^1.2 (ft),
    σ_w = 0.1 W20, σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4. MIL-HDBK-1797 uses L_v = L_u/2 and
    L_w = h/2 in its Dryden version. W20 is 15, 30, 45 kt (7.7, 15.4, 23.2 m/s) for light,
    moderate and severe turbulence.

    Parameters
    ----------
    altitude : float
        Height above ground (m), ≥ 0.
    wind_at_20ft : float
        Wind speed W20 at 20 ft (6.1 m) above ground (m/s), ≥ 0.

    Returns
    -------
    dict
        ``sigma`` (σ_u, σ_v, σ_w) in m/s and ``scale_length`` (L_u, L_v, L_w) in m.
    """
    if not (math.isfinite(altitude) and altitude >= 0.0):
        raise ParameterError(f"altitude must be a finite number >= 0 m, got {altitude!r}")
    if not (math.isfinite(wind_at_20ft) and wind_at_20ft >= 0.0):
        raise ParameterError(f"wind speed at 20 ft must be >= 0 m/s, got {wind_at_20ft!r}")
    h = max(altitude / FEET, 10.0)
    factor = 0.177 + 0.000823 * h
    L_uv = h / factor**1.2 * FEET
    sigma_w = 0.1 * wind_at_20ft
    sigma_uv = sigma_w / factor**0.4
    return {"sigma": (sigma_uv, sigma_uv, sigma_w), "scale_length": (L_uv, L_uv, h * FEET)}


def dryden_filter(component: str, sigma: float, length: float,
                  airspeed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space (A, G, C) of the Dryden filter of ``component`` ("u", "v" or "w").

    u: ẋ = −(V/L) x + G η, y = x, G = (V/L) σ √(2L/(πV)). v, w: controllable canonical form of
    K (1 + √3 τ s)/(1 + τ s)² = (K/τ²)(√3 τ s + 1)/(s + 1/τ)², K = σ √(L/(πV)), τ = L/V.

    Parameters
    ----------
    component : str
        ``"u"``, ``"v"`` or ``"w"``.
    sigma : float
        Turbulence intensity σ of the component (m/s).
    length : float
        Scale length L (m).
    airspeed : float
        Speed V at which the turbulence passes the vehicle (m/s).

    Returns
    -------
    A : array of shape (n, n)
        System matrix (1/s); n = 1 for u, 2 for v and w.
    G : array of shape (n, 1)
        Input matrix of the white noise η of intensity π.
    C : array of shape (1, n)
        Output matrix: the gust velocity (m/s) is C x.

    Raises
    ------
    ValueError
        ``component`` is not one of the three.
    """
    tau = length / airspeed
    if component == "u":
        a = 1.0 / tau
        return (np.array([[-a]]), np.array([[a * sigma * math.sqrt(2.0 * tau / math.pi)]]),
                np.array([[1.0]]))
    if component in ("v", "w"):
        a = 1.0 / tau
        gain = sigma * math.sqrt(tau / math.pi)
        return (np.array([[0.0, 1.0], [-a * a, -2.0 * a]]), np.array([[0.0], [1.0]]),
                np.array([[gain / tau**2, gain * math.sqrt(3.0) / tau]]))
    raise ValueError(f"unknown turbulence component {component!r}")


def dryden_psd(component: str, sigma: float, length: float, airspeed: float,
               omega: np.ndarray) -> np.ndarray:
    """One-sided Dryden spectrum Φ(ω) ((m/s)² per rad/s) of MIL-F-8785C, ∫₀^∞ Φ dω = σ².

    Parameters
    ----------
    component : str
        ``"u"`` for the longitudinal form; any other value gives the lateral/vertical form
        of ``"v"`` and ``"w"``.
    sigma : float
        Turbulence intensity σ (m/s).
    length : float
        Scale length L (m).
    airspeed : float
        Speed V at which the turbulence passes the vehicle (m/s).
    omega : array
        Angular frequencies ω (rad/s).

    Returns
    -------
    array
        Φ(ω), the shape of ``omega``.
    """
    x = length * np.asarray(omega, dtype=float) / airspeed
    if component == "u":
        return sigma**2 * 2.0 * length / (math.pi * airspeed) / (1.0 + x * x)
    return sigma**2 * length / (math.pi * airspeed) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


def one_minus_cosine_gust(t: float, start: float, duration: float, amplitude: float) -> float:
    """(A/2)(1 − cos(2π (t − t₀)/D)) on [t₀, t₀ + D], 0 elsewhere (m/s).

    Parameters
    ----------
    t : float
        Time (s).
    start : float
        Gust start t₀ (s).
    duration : float
        Gust length D (s), > 0.
    amplitude : float
        Peak A, reached at t₀ + D/2 (m/s).
    """
    if start <= t <= start + duration:
        return 0.5 * amplitude * (1.0 - math.cos(2.0 * math.pi * (t - start) / duration))
    return 0.0


def drag_force(airspeed_vector, air_density: float, drag_area, linear_drag):
    """F_i = c_i v_a,i + ½ ρ (C_D A)_i |v_a| v_a,i (N) for the airspeed v_a = w − v (m/s).

    Parameters
    ----------
    airspeed_vector : sequence of 3 floats
        Air velocity relative to the vehicle, v_a = w − v, inertial axes (m/s).
    air_density : float
        ρ (kg/m³).
    drag_area : sequence of 3 floats
        (C_D A)_i per inertial axis (m²).
    linear_drag : sequence of 3 floats
        c_i per inertial axis (N·s/m).

    Returns
    -------
    tuple of 3 floats
        The drag force on the vehicle along the inertial axes (N).
    """
    ax, ay, az = airspeed_vector
    speed = math.sqrt(ax * ax + ay * ay + az * az)
    half_rho = 0.5 * air_density
    return tuple((linear_drag[i] + half_rho * drag_area[i] * speed) * airspeed_vector[i]
                 for i in range(3))


class _BoxMuller:
    """Standard normal variates from PCG64's raw 64-bit stream (stable across numpy)."""

    def __init__(self, seed: int):
        self.generator = np.random.PCG64(seed)

    def normals(self, count: int) -> list[float]:
        """``count`` independent N(0, 1) variates (one Box–Muller pair per two raw draws)."""
        raw = self.generator.random_raw(2 * ((count + 1) // 2)).tolist()
        out = []
        for i in range(0, len(raw), 2):
            u1 = 1.0 - (raw[i] >> 11) * 2.0**-53      # in (0, 1]
            u2 = (raw[i + 1] >> 11) * 2.0**-53         # in [0, 1)
            radius = math.sqrt(-2.0 * math.log(u1))
            out += [radius * math.cos(2.0 * math.pi * u2), radius * math.sin(2.0 * math.pi * u2)]
        return out[:count]


class WindModel:
    """The wind of :class:`WindParameters`, sampled every ``step`` seconds.

    Parameters
    ----------
    params : WindParameters
    step : float
        Sample step h (s): the turbulence filters are discretised exactly for it.

    Call :meth:`sample` once per step, in order, with the time t_k and the vehicle's velocity
    at t_k; it returns the wind and the drag force held over [t_k, t_k + h). Each call draws
    five normal variates (one for u_g's filter, two each for v_g's and w_g's), whatever σ is.
    """

    COMPONENTS = ("u", "v", "w")
    _NORMALS = ((0, 1), (1, 3), (3, 5))  # slices of the five variates drawn per sample

    def __init__(self, params: WindParameters, step: float):
        self.params = params.validate()
        if not (math.isfinite(step) and step > 0.0):
            raise ParameterError(f"parameter 'sample_time' must be a finite number > 0, "
                                 f"got {step!r}")
        self.step = step
        self._filters = []
        for comp, sigma, length in zip(self.COMPONENTS, params.sigma, params.scale_length):
            A, G, C = dryden_filter(comp, sigma, length, params.airspeed)
            phi, Q = discrete_noise(A, G, NOISE_INTENSITY, step)
            P = stationary_covariance(A, G, NOISE_INTENSITY)
            self._filters.append((phi, _psd_square_root(Q), _psd_square_root(P), C))
        mx, my = params.mean[0], params.mean[1]
        norm = math.hypot(mx, my)
        cx, cy = (mx / norm, my / norm) if norm > 0.0 else (1.0, 0.0)
        # rows: inertial x, y, z; columns: the u (along the horizontal mean wind), v (to its
        # left, z × u) and w (up) directions
        self._axes = ((cx, -cy, 0.0), (cy, cx, 0.0), (0.0, 0.0, 1.0))
        self.reset()

    def reset(self) -> None:
        """Back to the start: the random stream from the seed, a stationary initial state."""
        self._random = _BoxMuller(self.params.seed)
        n = self._random.normals(5)
        self.states = [matvec(S_P, n[a:b]) for (_, _, S_P, _), (a, b)
                       in zip(self._filters, self._NORMALS)]

    def turbulence(self) -> tuple[float, float, float]:
        """(u_g, v_g, w_g) at the current sample (m/s)."""
        return tuple(float(matvec(C, x)[0]) for (_, _, _, C), x in zip(self._filters, self.states))

    def sample(self, t: float, velocity) -> dict:
        """Wind (m/s) and drag force (N) at t_k for the vehicle velocity (m/s); advances.

        Parameters
        ----------
        t : float
            The sample time t_k (s); it sets the gust, the turbulence is the filters'
            current output whatever t is.
        velocity : sequence of 3 floats
            The vehicle's velocity at t_k in the inertial frame (m/s).

        Returns
        -------
        dict
            ``wind`` (3 floats, inertial), ``force`` (3 floats, inertial), ``turbulence``
            (u_g, v_g, w_g).
        """
        p = self.params
        turb = self.turbulence()
        R = self._axes
        wind = tuple(p.mean[i] + R[i][0] * turb[0] + R[i][1] * turb[1] + R[i][2] * turb[2]
                     + one_minus_cosine_gust(t, p.gust_start, p.gust_duration,
                                             p.gust_amplitude[i]) for i in range(3))
        air = tuple(wind[i] - velocity[i] for i in range(3))
        force = drag_force(air, p.air_density, p.drag_area, p.linear_drag)
        n = self._random.normals(5)
        self.states = [matvec(phi, x) + matvec(S_Q, n[a:b]) for (phi, S_Q, _, _), x, (a, b)
                       in zip(self._filters, self.states, self._NORMALS)]
        return {"wind": wind, "force": force, "turbulence": turb}

    def get_state(self) -> dict:
        """The complete internal state as JSON-ready data."""
        return {"states": [x.tolist() for x in self.states],
                "random": self._random.generator.state}

    def set_state(self, state: dict) -> None:
        """Restore a state returned by :meth:`get_state`.

        Parameters
        ----------
        state : dict
            ``states`` (the state vectors of the u, v and w filters, as lists) and
            ``random`` (the PCG64 bit generator's state).
        """
        self.states = [np.array(x, dtype=float) for x in state["states"]]
        self._random.generator.state = state["random"]


def _psd_square_root(S: np.ndarray) -> np.ndarray:
    """A square root R of a positive-semidefinite S (S = R Rᵀ, R = V Λ^½ from S = V Λ Vᵀ):
    robust for the nearly singular noise covariance of a short step, and zero for σ = 0.
    The eigenvectors are :func:`.fixed_order.symmetric_eigen`'s, signs included: the same in
    every process, so a seed draws the same wind everywhere."""
    values, vectors = symmetric_eigen(S)
    return vectors * np.sqrt(np.clip(values, 0.0, None))
