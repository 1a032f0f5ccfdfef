"""The quadrotor's tracking metrics of a co-simulation run, computed while it runs.

The scenario's ``[metrics]`` table names the instances that play the paper's roles (the
plant, the E-SSPC and the H∞ controller: ``plant``, ``mpc``, ``hinf`` by default), the
position window (``window``, s) and the attitude tolerance (``tolerance``, rad).
:class:`TrackingMetrics` is an observer of the recorded rows: it keeps only running
quantities and the bounded tails it needs, so its memory does not grow with the run, and it
gives exactly — to the last bit — the floats that the batch reference
:func:`quadcosim.models.metrics.tracking_metrics` computes from the whole table (sums through
:class:`~quadcosim.paper.online.PairwiseSum`; each disturbance window's error is spilled to a
temporary file for the settling time, whose band is known only at the window's end). A
metric whose window the run does not cover is None with the reason, as the batch reference
gives it (its module docstring): which ones is known before the first row.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadcosim.errors import UserError
from quadcosim.models import kernels
from quadcosim.models.metrics import (
    ANGLES,
    CHANNEL_AXIS,
    DEFAULT_TOLERANCE,
    DEFAULT_WINDOW,
    SETTLE_FRACTION,
    SETTLED_AFTER_S,
    STEADY_STATE_KEYS,
    TAIL_S,
    attitude_gaps,
    reference_positions,
    settled_gap,
    step_gap,
    tail_gap,
    unavailable_position,
    unavailable_response,
    window_gap,
)
from quadcosim.models.parameters import DisturbanceStep
from quadcosim.models.trajectories import TrajectorySpec
from quadcosim.orchestrator.observers import Observer
from quadcosim.orchestrator.structure import Scenario

from .online import PairwiseSum

#: E-SSPC parameter of each TrajectorySpec field (the reference is rebuilt from them).
TRAJECTORY_PARAMETERS = {"center_x": "traj_center_x", "center_y": "traj_center_y",
                         "z0": "traj_z0", "radius": "traj_radius", "omega": "traj_omega",
                         "climb_rate": "traj_climb_rate", "yaw": "traj_yaw"}
_SPILL_CHUNK = 65536


@dataclass(frozen=True)
class Roles:
    """What ``[metrics]`` says (docs/scenarios.md).

    Attributes
    ----------
    enabled : bool
    plant, mpc, hinf : str
        Instance names of the plant, the E-SSPC and the H∞ controller.
    window : (float, float)
        Interval of the position metrics (s).
    tolerance : float
        Attitude band of the "back within" time (rad).
    """

    enabled: bool = True
    plant: str = "plant"
    mpc: str = "mpc"
    hinf: str = "hinf"
    window: tuple[float, float] = DEFAULT_WINDOW
    tolerance: float = DEFAULT_TOLERANCE


def roles(scenario: Scenario) -> Roles:
    """The scenario's ``[metrics]`` table, checked; a UserError names the field.

    Parameters
    ----------
    scenario : Scenario
        Its ``options["metrics"]``.
    """
    table = dict(scenario.options.get("metrics", {}))
    where = f"{scenario.origin}: metrics"
    allowed = {"enabled", "plant", "mpc", "hinf", "window", "tolerance"}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise UserError(f"{where}.{unknown[0]}: unknown field (expected one of: "
                        f"{', '.join(sorted(allowed))})")
    for name in ("plant", "mpc", "hinf"):
        if not isinstance(table.get(name, ""), str):
            raise UserError(f"{where}.{name}: expected an instance name")
    if not isinstance(table.get("enabled", True), bool):
        raise UserError(f"{where}.enabled: expected true or false")
    window = table.get("window", Roles.window)
    if not (isinstance(window, (list, tuple)) and len(window) == 2
            and all(isinstance(w, (int, float)) and not isinstance(w, bool) for w in window)
            and window[0] < window[1]):
        raise UserError(f"{where}.window: expected [start, end] in s with start < end, "
                        f"got {window!r}")
    tolerance = table.get("tolerance", Roles.tolerance)
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or \
            not tolerance > 0:
        raise UserError(f"{where}.tolerance: expected a number > 0 (rad), got {tolerance!r}")
    return Roles(bool(table.get("enabled", True)), table.get("plant", "plant"),
                 table.get("mpc", "mpc"), table.get("hinf", "hinf"),
                 (float(window[0]), float(window[1])), float(tolerance))


def reference_trajectory(scenario: Scenario, mpc: str = "mpc"):
    """The E-SSPC instance's reference trajectory, from its parameters (None if it has none).

    Parameters
    ----------
    scenario : Scenario
    mpc : str
        The E-SSPC's instance name.

    Notes
    -----
    A relative ``waypoints_file`` is relative to the scenario's folder (docs/scenarios.md);
    quadcosim.paper's loader has already made it absolute for the FMU.
    """
    inst = scenario.instances.get(mpc)
    if inst is None or "trajectory" not in inst.variables:
        return None
    kwargs = {key: float(inst.value(name)) for key, name in TRAJECTORY_PARAMETERS.items()
              if name in inst.variables}
    kind = str(inst.value("trajectory"))
    if kind == "waypoints" and "waypoints_file" in inst.variables:
        path = Path(str(inst.value("waypoints_file")))
        path = path if path.is_absolute() else scenario.origin.parent / path
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise UserError(f"{scenario.origin}: {mpc}.waypoints_file: cannot read {path} "
                            f"({exc.strerror})") from None
        kwargs.update(waypoints_csv=text, source=str(path))
    return TrajectorySpec(kind=kind, **kwargs).build()


def disturbance_steps(scenario: Scenario, plant: str = "plant") -> list[DisturbanceStep]:
    """The scenario's ``set`` events on the plant's disturbance inputs, as DisturbanceSteps.

    Parameters
    ----------
    scenario : Scenario
    plant : str
        The plant's instance name.
    """
    return [DisturbanceStep(e.time, e.variable[1], e.value) for e in scenario.events
            if e.action == "set" and e.variable[0] == plant and e.variable[1].startswith("dist_")]


def needed_columns(r: Roles) -> list[str]:
    """The recorded columns the metrics read.

    Parameters
    ----------
    r : Roles
        The instance names.
    """
    return ([f"{r.plant}.{a}" for a in ("x", "y", "z", *ANGLES)]
            + [f"{r.hinf}.{a}_d" for a in ANGLES] + [f"{r.hinf}.tau_{a}" for a in ANGLES]
            + [f"{r.mpc}.U1"])


def _first(lo: int, hi: int, predicate: Callable[[int], bool]) -> int:
    """Smallest j in [lo, hi) with ``predicate(j)`` (monotone: False … False True … True),
    hi if none."""
    while lo < hi:
        mid = (lo + hi) // 2
        if predicate(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


class _Response:
    """One disturbance window of disturbance_response (models.metrics), streamed."""

    def __init__(self, step: DisturbanceStep, axis: str, rows: tuple[int, int], tail_from: int,
                 start: float, time_of: Callable[[int], float], tolerance: float):
        self.step, self.axis = step, axis
        self.lo, self.hi, self.tail_from = rows[0], rows[1], tail_from
        self.start, self.time_of, self.tolerance = start, time_of, tolerance
        self.peak, self.peak_row = -1.0, -1
        self.outside_tolerance = -1
        self.tail: list[np.ndarray] = []
        self.spill = tempfile.TemporaryFile()

    def feed(self, first_row: int, error: np.ndarray) -> None:
        lo, hi = max(self.lo, first_row), min(self.hi, first_row + error.size)
        if lo >= hi:
            return
        e = error[lo - first_row:hi - first_row]
        magnitude = np.abs(e)
        k = int(np.argmax(magnitude))
        if magnitude[k] > self.peak:  # strictly: the first of equal maxima, as argmax
            self.peak, self.peak_row = float(magnitude[k]), lo + k
        outside = np.nonzero(~(magnitude <= self.tolerance))[0]
        if outside.size:
            self.outside_tolerance = lo + int(outside[-1])
        if hi > self.tail_from:
            self.tail.append(e[max(self.tail_from - lo, 0):].copy())
        e.tofile(self.spill)

    def _stays_within(self, last_outside: int) -> float:
        if last_outside < 0:
            return 0.0
        return float(self.time_of(last_outside + 1) - self.start) \
            if last_outside + 1 < self.hi else math.nan

    def result(self) -> dict:
        steady = float(np.mean(np.concatenate(self.tail)))
        band = SETTLE_FRACTION * abs(self.peak - steady)
        self.spill.seek(0)
        last_outside, row = -1, self.lo
        while True:  # the settling band is known only now: read the window back in chunks
            chunk = np.fromfile(self.spill, dtype=np.float64, count=_SPILL_CHUNK)
            if chunk.size == 0:
                break
            outside = np.nonzero(~(np.abs(chunk - steady) <= band))[0]
            if outside.size:
                last_outside = row + int(outside[-1])
            row += chunk.size
        self.spill.close()
        response = {"start_s": float(self.start), "peak_rad": self.peak,
                    "peak_deg": math.degrees(self.peak),
                    "time_of_peak_s": float(self.time_of(self.peak_row) - self.start),
                    "time_within_tolerance_s": self._stays_within(self.outside_tolerance),
                    "settling_time_2pct_s": self._stays_within(last_outside),
                    "steady_state_error_rad": steady}
        response.update(channel=self.step.channel, axis=self.axis, value=self.step.value)
        return response


class TrackingMetrics(Observer):
    """tracking_metrics of the run, from the recorded rows as they come (module docstring).

    Parameters
    ----------
    trajectory : Trajectory
        The reference that is flown.
    disturbances : sequence of DisturbanceStep
        Steps whose responses are measured.
    r : Roles
        Instance names, window and tolerance.

    Attributes
    ----------
    metrics : dict or None
        After a complete run: the same dict as ``tracking_metrics``.
    skipped : str
        Why there are no metrics (empty when there are).
    """

    def __init__(self, trajectory, disturbances, r: Roles = Roles()):
        self.trajectory, self.disturbances, self.roles = trajectory, list(disturbances), r
        self.metrics: dict | None = None
        self.skipped = ""
        self.complete = False

    # -- the rows of each quantity, known before the run starts --------------------------
    def started(self, execution) -> None:
        sc, r = execution.scenario, self.roles
        every, n = sc.recording.every, execution.n_rows
        self.n = n
        self._reference = kernels.compiled_trajectory(self.trajectory)  # one C call a block
        time_of = self.time_of = lambda j: sc.time_at(j * every)
        t0, t_last = time_of(0), time_of(n - 1)
        self._col = {name: execution.columns.index(name) for name in needed_columns(r)}
        self.t0, self.t_last = t0, t_last
        window = self.window = r.window
        self.position_gap = window_gap(t0, t_last, window)
        p0 = _first(0, n, lambda j: time_of(j) >= window[0] - 1e-12)
        p1 = _first(p0, n, lambda j: time_of(j) > window[1] + 1e-12)
        if not self.position_gap and p1 <= p0:
            self.position_gap = (f"no recorded sample in the window [{window[0]:g}, "
                                 f"{window[1]:g}] s")
        self.position_rows = (p0, p1) if not self.position_gap else (0, 0)
        if not self.position_gap:
            self.sum_norm2 = PairwiseSum(p1 - p0)
            self.sum_axis = [PairwiseSum(p1 - p0) for _ in range(3)]
        self.max_norm, self.max_axis, self.final_norm = -1.0, [-1.0] * 3, math.nan
        moment = sorted((d for d in self.disturbances if d.channel in CHANNEL_AXIS),
                        key=lambda d: d.time)
        inside = [i for i, d in enumerate(moment) if not step_gap(t0, t_last, d)]
        # in time order: a _Response, or the reason there is none
        self.outcomes: list = [step_gap(t0, t_last, d) for d in moment]
        self.responses = []
        for k, i in enumerate(inside):
            d = moment[i]
            end = moment[inside[k + 1]].time if k + 1 < len(inside) else float(t_last) + 1e-9
            lo = _first(0, n, lambda j, s=d.time: time_of(j) >= s - 1e-12)
            hi = _first(lo, n, lambda j, e=end: time_of(j) >= e - 1e-12)
            if hi <= lo:
                self.outcomes[i] = (f"no recorded sample in the response window "
                                    f"[{d.time:g}, {end:g}) s")
                continue
            last_rel = time_of(hi - 1) - d.time
            tail_from = _first(lo, hi, lambda j, s=d.time, c=last_rel - TAIL_S:
                               time_of(j) - s >= c)
            self.outcomes[i] = _Response(d, CHANNEL_AXIS[d.channel], (lo, hi), tail_from,
                                         d.time, time_of, r.tolerance)
            self.responses.append(self.outcomes[i])
        self.steps = moment
        settled_from = min(t0 + SETTLED_AFTER_S, t_last)
        self.settled_from = _first(0, n, lambda j: time_of(j) >= settled_from)
        self.tail_from = _first(0, n, lambda j: time_of(j) >= t_last - TAIL_S)
        self.max_attitude = dict.fromkeys(ANGLES, -1.0)
        self.attitude_tail: dict[str, list[np.ndarray]] = {a: [] for a in ANGLES}
        if n > 1:
            self.effort_U1, self.effort_tau = PairwiseSum(n - 1), PairwiseSum(n - 1)
        self._previous: np.ndarray | None = None  # (time, U1², τ²) of the last row seen
        self._row = 0

    # -- the rows ---------------------------------------------------------------------------
    def recorded(self, rows: np.ndarray) -> None:
        # a diverging run's errors overflow to inf, which the metrics then report as such
        with np.errstate(over="ignore", invalid="ignore"):
            self._accumulate(rows)

    def _accumulate(self, rows: np.ndarray) -> None:
        col, r = self._col, self.roles
        first, m = self._row, rows.shape[0]
        self._row += m
        time = rows[:, 0]
        p0, p1 = self.position_rows
        lo, hi = max(p0, first), min(p1, first + m)
        if lo < hi:
            part = rows[lo - first:hi - first]
            ref = reference_positions(self._reference, part[:, 0])
            err = np.stack([part[:, col[f"{r.plant}.{a}"]] for a in "xyz"], axis=1) - ref
            norm = np.linalg.norm(err, axis=1)
            self.sum_norm2.add(norm ** 2)
            self.max_norm = max(self.max_norm, float(norm.max()))
            for i in range(3):
                self.sum_axis[i].add(err[:, i] ** 2)
                self.max_axis[i] = max(self.max_axis[i], float(np.abs(err[:, i]).max()))
            if hi == p1:
                self.final_norm = float(norm[-1])
        errors = {a: rows[:, col[f"{r.hinf}.{a}_d"]] - rows[:, col[f"{r.plant}.{a}"]]
                  for a in ANGLES}
        for response in self.responses:
            response.feed(first, errors[response.axis])
        s = max(self.settled_from - first, 0)
        t = max(self.tail_from - first, 0)
        for a in ANGLES:
            if s < m:
                self.max_attitude[a] = max(self.max_attitude[a],
                                           float(np.abs(errors[a][s:]).max()))
            if t < m:
                self.attitude_tail[a].append(errors[a][t:].copy())
        if self.n > 1:
            tau2 = sum(rows[:, col[f"{r.hinf}.tau_{a}"]] ** 2 for a in ANGLES)
            block = np.stack([time, rows[:, col[f"{r.mpc}.U1"]] ** 2, tau2], axis=1)
            if self._previous is not None:
                block = np.concatenate([self._previous[None, :], block])
            dt = np.diff(block[:, 0])
            self.effort_U1.add(block[:-1, 1] * dt)
            self.effort_tau.add(block[:-1, 2] * dt)
            self._previous = block[-1].copy()

    def finished(self, execution, complete: bool) -> None:
        self.complete = complete
        if not complete:
            for response in self.responses:
                response.spill.close()
            return
        if self.n < 2:
            self.skipped = "no rows"
            return
        if self.position_gap:
            position = unavailable_position(self.window, self.position_gap)
        else:
            position = {"window_s": [float(self.window[0]), float(self.window[1])],
                        "rmse_3d_m": float(np.sqrt(self.sum_norm2.mean())),
                        "max_3d_m": self.max_norm}
            for i, axis in enumerate("xyz"):
                position[f"rmse_{axis}_m"] = float(np.sqrt(self.sum_axis[i].mean()))
                position[f"max_{axis}_m"] = self.max_axis[i]
            position["final_error_m"] = self.final_norm
        t0, t_last = self.t0, self.t_last
        attitude = {"max_abs_error_after_2s_rad": None if settled_gap(t0, t_last) else
                    max(self.max_attitude[a] for a in ANGLES)}
        if tail_gap(t0, t_last):
            attitude.update(dict.fromkeys(STEADY_STATE_KEYS))
        else:
            attitude.update({f"steady_state_error_{a}_rad":
                             float(np.mean(np.concatenate(self.attitude_tail[a])))
                             for a in ANGLES})
        if attitude_gaps(t0, t_last):
            attitude["unavailable"] = attitude_gaps(t0, t_last)
        self.metrics = {
            "position": position,
            "disturbance_responses": [
                outcome.result() if isinstance(outcome, _Response) else
                unavailable_response(step, outcome)
                for step, outcome in zip(self.steps, self.outcomes)],
            "attitude": attitude,
            "effort": {"integral_U1_squared_N2s": self.effort_U1.total(),
                       "integral_tau_squared_N2m2s": self.effort_tau.total()},
        }

    def contribute(self, summary: dict) -> None:
        if self.complete:  # an incomplete run has no metrics
            summary["metrics"] = self.metrics
            if self.metrics is None:
                summary["metrics_skipped"] = self.skipped


def tracking_observer(scenario: Scenario) -> tuple[Observer | None, str]:
    """The TrackingMetrics observer for a scenario, or None and the reason it has none.

    Parameters
    ----------
    scenario : Scenario
        Its roles, recorded columns, E-SSPC parameters and events.
    """
    r = roles(scenario)
    if not r.enabled:
        return None, "disabled in the scenario"
    columns = scenario.recording.columns
    missing = [c for c in needed_columns(r) if c not in columns]
    if missing:
        return None, "columns not recorded: " + ", ".join(missing)
    trajectory = reference_trajectory(scenario, r.mpc)
    if trajectory is None:
        return None, f"instance {r.mpc!r} has no trajectory parameters"
    return TrackingMetrics(trajectory, disturbance_steps(scenario, r.plant), r), ""


class SkippedMetrics(Observer):
    """Records in the summary why a run has no tracking metrics.

    Parameters
    ----------
    reason : str
        Why (``summary.json`` → ``metrics_skipped``).
    """

    def __init__(self, reason: str):
        self.reason = reason
        self.complete = False

    def finished(self, execution, complete: bool) -> None:
        self.complete = complete

    def contribute(self, summary: dict) -> None:
        if self.complete:
            summary["metrics"] = None
            summary["metrics_skipped"] = self.reason


__all__ = ["Roles", "SkippedMetrics", "TRAJECTORY_PARAMETERS", "TrackingMetrics",
           "disturbance_steps", "needed_columns", "reference_trajectory", "roles",
           "tracking_observer"]

