"""Reference trajectories: position, velocity and acceleration at any time, plus yaw.

Every trajectory answers ``evaluate(t)`` for any t (the E-SSPC asks for its future
horizon), returning a :class:`TrajectoryPoint`. Units: m, m/s, m/s², rad.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import numpy as np

from .fixed_order import tridiagonal_solve
from .parameters import ParameterError


@dataclass(frozen=True)
class TrajectoryPoint:
    """Reference at one instant.

    Attributes
    ----------
    position, velocity, acceleration : tuple of 3 floats
        Inertial-frame reference (m, m/s, m/s²).
    yaw : float
        Yaw reference ψ_d (rad).
    """

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    acceleration: tuple[float, float, float]
    yaw: float


class Trajectory:
    """Base class: subclasses implement :meth:`evaluate`."""

    def evaluate(self, t: float) -> TrajectoryPoint:  # pragma: no cover - interface
        """The reference at time ``t`` (s), defined for any t (also before 0 and beyond
        the end of a finite trajectory)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Helix(Trajectory):
    """A vertical helix about (center_x, center_y); the paper's reference with the defaults (§5).

    x = cx + r cos(ω t), y = cy + r sin(ω t), z = z0 + c t, ψ = yaw; paper: r = 0.5 m,
    ω = 0.5 rad/s, z0 = 1 m, c = 0.1 m/s, ψ = π/3. A circle is a helix with c = 0.

    Attributes
    ----------
    radius : float
        Radius r (m).
    omega : float
        Angular rate ω about the vertical axis (rad/s).
    z0 : float
        Height at t = 0 (m).
    climb_rate : float
        Vertical speed c (m/s).
    yaw : float
        Constant yaw reference ψ_d (rad).
    center_x, center_y : float
        Centre (cx, cy) of the helix in the horizontal plane (m).
    """

    radius: float = 0.5
    omega: float = 0.5
    z0: float = 1.0
    climb_rate: float = 0.1
    yaw: float = math.pi / 3
    center_x: float = 0.0
    center_y: float = 0.0

    def evaluate(self, t: float) -> TrajectoryPoint:
        """Position, velocity and acceleration of the helix at ``t`` (s), derived
        analytically; the acceleration is the centripetal −r ω² (cos ω t, sin ω t, 0)."""
        r, w = self.radius, self.omega
        c, s = math.cos(w * t), math.sin(w * t)
        return TrajectoryPoint((self.center_x + r * c, self.center_y + r * s,
                                self.z0 + self.climb_rate * t),
                               (-r * w * s, r * w * c, self.climb_rate),
                               (-r * w * w * c, -r * w * w * s, 0.0), self.yaw)


def circle(radius: float = 1.0, omega: float = 0.5, z: float = 1.0, yaw: float = 0.0,
           center_x: float = 0.0, center_y: float = 0.0) -> Helix:
    """A horizontal circle: a helix that does not climb.

    Parameters
    ----------
    radius : float
        Radius (m).
    omega : float
        Angular rate (rad/s).
    z : float
        Constant height (m).
    yaw : float
        Constant yaw reference (rad).
    center_x, center_y : float
        Centre of the circle (m).

    Returns
    -------
    Helix
        With ``climb_rate`` = 0 and ``z0`` = z.
    """
    return Helix(radius, omega, z, 0.0, yaw, center_x, center_y)


@dataclass(frozen=True)
class Hover(Trajectory):
    """A fixed set-point (m) and yaw (rad).

    Attributes
    ----------
    x, y, z : float
        Set-point position (m).
    yaw : float
        Yaw reference (rad).
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 1.0
    yaw: float = 0.0

    def evaluate(self, t: float) -> TrajectoryPoint:
        """The set-point at any ``t`` (s), with zero velocity and acceleration."""
        return TrajectoryPoint((self.x, self.y, self.z), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                               self.yaw)


@dataclass(frozen=True)
class FigureEight(Trajectory):
    """A horizontal lemniscate of Gerono about (center_x, center_y) at height z:
    x = cx + a sin(ω t), y = cy + (a/2) sin(2 ω t).

    Attributes
    ----------
    amplitude : float
        Half-width a along x (m); the half-width along y is a/2.
    omega : float
        Angular rate ω of the x motion (rad/s); one loop of the eight takes 2π/ω s.
    z : float
        Constant height (m).
    yaw : float
        Constant yaw reference (rad).
    center_x, center_y : float
        Centre (cx, cy) of the eight (m).
    """

    amplitude: float = 1.0
    omega: float = 0.3
    z: float = 1.0
    yaw: float = 0.0
    center_x: float = 0.0
    center_y: float = 0.0

    def evaluate(self, t: float) -> TrajectoryPoint:
        """Position, velocity and acceleration of the eight at ``t`` (s), derived
        analytically."""
        a, w = self.amplitude, self.omega
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return TrajectoryPoint((self.center_x + a * s1, self.center_y + 0.5 * a * s2, self.z),
                               (a * w * c1, a * w * c2, 0.0),
                               (-a * w * w * s1, -2.0 * a * w * w * s2, 0.0), self.yaw)


class Waypoints(Trajectory):
    """Time-stamped way-points joined by a clamped cubic spline (C² position).

    The vehicle is at rest at the first and last way-point (zero end velocities); before
    the first time and after the last the reference holds the end point.

    Parameters
    ----------
    times : array of shape (n,)
        Strictly increasing times (s), n ≥ 2.
    positions : array of shape (n, 3)
        Way-point positions (m).
    yaw : array of shape (n,), optional
        Yaw at each way-point (rad), linearly interpolated; 0 if omitted.
    """

    def __init__(self, times, positions, yaw=None):
        t = np.asarray(times, dtype=float)
        p = np.asarray(positions, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ParameterError("way-points need at least 2 time stamps")
        if p.shape != (t.size, 3):
            raise ParameterError(f"way-point positions must have shape ({t.size}, 3), "
                                 f"got {p.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ParameterError("way-point times and positions must be finite")
        if np.any(np.diff(t) <= 0):
            index = int(np.argmax(np.diff(t) <= 0)) + 1
            raise ParameterError(f"way-point times must increase strictly (row {index + 1}: "
                                 f"t = {t[index]} after {t[index - 1]})")
        self.times = t
        self.positions = p
        self.yaw_values = np.zeros(t.size) if yaw is None else np.asarray(yaw, dtype=float)
        self._second_derivatives = _clamped_spline_second_derivatives(t, p)

    @classmethod
    def from_csv_text(cls, text: str, source: str = "<way-points>") -> Waypoints:
        """Parse CSV text with a header ``t,x,y,z[,yaw]`` (s, m, m, m, rad).

        Errors name ``source`` and the line, e.g. ``path.csv:4: expected 4 or 5 numbers``.

        Parameters
        ----------
        text : str
            The CSV: blank lines and lines starting with ``#`` are ignored, the first other
            line is the header (case-insensitive), then one way-point per line.
        source : str
            Name of the text in error messages (e.g. its file name).

        Returns
        -------
        Waypoints

        Raises
        ------
        ParameterError
            A bad header, a row of the wrong length, a field that is not a number, fewer
            than 2 way-points, or times that do not increase strictly.
        """
        rows, lines = [], io.StringIO(text).read().splitlines()
        header = None
        for number, raw in enumerate(lines, start=1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            fields = [f.strip() for f in line.split(",")]
            if header is None:
                header = [f.lower() for f in fields]
                if header[:4] != ["t", "x", "y", "z"] or header[4:] not in ([], ["yaw"]):
                    raise ParameterError(f"{source}:{number}: expected the header "
                                         f"'t,x,y,z' or 't,x,y,z,yaw', got '{line}'")
                continue
            if len(fields) != len(header):
                raise ParameterError(f"{source}:{number}: expected {len(header)} numbers, "
                                     f"got {len(fields)}")
            try:
                rows.append([float(f) for f in fields])
            except ValueError:
                raise ParameterError(f"{source}:{number}: not a number in '{line}'") from None
        if header is None or len(rows) < 2:
            raise ParameterError(f"{source}: need a header and at least 2 way-points")
        data = np.array(rows)
        try:
            return cls(data[:, 0], data[:, 1:4], data[:, 4] if data.shape[1] == 5 else None)
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None

    def evaluate(self, t: float) -> TrajectoryPoint:
        """The spline's position, velocity and acceleration at ``t`` (s); outside the
        way-points' time span the end point at rest. The yaw is interpolated linearly
        and held beyond the ends."""
        ts, p, m2 = self.times, self.positions, self._second_derivatives
        yaw = float(np.interp(t, ts, self.yaw_values))
        if t <= ts[0] or t >= ts[-1]:
            end = p[0] if t <= ts[0] else p[-1]
            zero = (0.0, 0.0, 0.0)
            return TrajectoryPoint(tuple(float(v) for v in end), zero, zero, yaw)
        i = int(np.searchsorted(ts, t, side="right")) - 1
        h = ts[i + 1] - ts[i]
        a, b = (ts[i + 1] - t) / h, (t - ts[i]) / h
        pos = a * p[i] + b * p[i + 1] + ((a**3 - a) * m2[i] + (b**3 - b) * m2[i + 1]) * h * h / 6
        vel = ((p[i + 1] - p[i]) / h
               - (3 * a * a - 1) * h / 6 * m2[i] + (3 * b * b - 1) * h / 6 * m2[i + 1])
        acc = a * m2[i] + b * m2[i + 1]
        return TrajectoryPoint(tuple(map(float, pos)), tuple(map(float, vel)),
                               tuple(map(float, acc)), yaw)


def _clamped_spline_second_derivatives(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Second derivatives at the knots of the cubic spline with zero end slopes.

    The knots' equations form a diagonally dominant tridiagonal system, solved by the Thomas
    algorithm in :mod:`.fixed_order` (no LAPACK: the same bits in every process).
    """
    n = t.size
    h = np.diff(t)
    lower, diagonal, upper = np.zeros(n), np.zeros(n), np.zeros(n)
    rhs = np.zeros((n, p.shape[1]))
    slope = np.diff(p, axis=0) / h[:, None]
    diagonal[0], upper[0] = h[0] / 3, h[0] / 6
    rhs[0] = slope[0]
    lower[-1], diagonal[-1] = h[-1] / 6, h[-1] / 3
    rhs[-1] = -slope[-1]
    for i in range(1, n - 1):
        lower[i], diagonal[i], upper[i] = h[i - 1] / 6, (h[i - 1] + h[i]) / 3, h[i] / 6
        rhs[i] = slope[i] - slope[i - 1]
    return tridiagonal_solve(lower, diagonal, upper, rhs)




TRAJECTORY_KINDS = ("helix", "circle", "hover", "figure_eight", "waypoints")


@dataclass(frozen=True)
class TrajectorySpec:
    """A trajectory described by flat scalar parameters (as an FMU or a scenario file has them).

    Attributes
    ----------
    kind : str
        One of :data:`TRAJECTORY_KINDS`.
    center_x, center_y : float
        Centre of the helix, circle or figure-eight; set-point of ``hover`` (m).
    z0 : float
        Start height of the helix; height of the others (m).
    radius : float
        Radius of helix and circle; amplitude of the figure-eight (m).
    omega : float
        Angular rate of helix, circle and figure-eight (rad/s).
    climb_rate : float
        Vertical speed of the helix (m/s).
    yaw : float
        Yaw reference (rad), except for way-points, which carry their own.
    waypoints_csv : str
        CSV text ``t,x,y,z[,yaw]`` for ``waypoints``.
    source : str
        Name used in error messages about the CSV (e.g. its file name).

    The defaults are the paper's helix.
    """

    kind: str = "helix"
    center_x: float = 0.0
    center_y: float = 0.0
    z0: float = 1.0
    radius: float = 0.5
    omega: float = 0.5
    climb_rate: float = 0.1
    yaw: float = math.pi / 3
    waypoints_csv: str = ""
    source: str = "<way-points>"

    def build(self) -> Trajectory:
        """The trajectory object, or a ParameterError naming the bad parameter."""
        for name in ("center_x", "center_y", "z0", "radius", "omega", "climb_rate", "yaw"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ParameterError(f"parameter 'traj_{name}' must be finite, got {value!r}")
        if self.kind == "helix":
            return Helix(self.radius, self.omega, self.z0, self.climb_rate, self.yaw,
                         self.center_x, self.center_y)
        if self.kind == "circle":
            return circle(self.radius, self.omega, self.z0, self.yaw, self.center_x,
                          self.center_y)
        if self.kind == "hover":
            return Hover(self.center_x, self.center_y, self.z0, self.yaw)
        if self.kind == "figure_eight":
            return FigureEight(self.radius, self.omega, self.z0, self.yaw, self.center_x,
                               self.center_y)
        if self.kind == "waypoints":
            return Waypoints.from_csv_text(self.waypoints_csv, self.source)
        raise ParameterError(f"parameter 'trajectory' must be one of {', '.join(TRAJECTORY_KINDS)}"
                             f", got {self.kind!r}")
