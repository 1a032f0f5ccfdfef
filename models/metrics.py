"""Tracking metrics of a recorded run.

A run is a time vector (s) and columns named ``instance.variable`` (the FMU variable names
docs/fmus.md lists), from the
in-process loop or from a co-simulation's results table. Position errors are taken against
the reference trajectory evaluated at the recorded instants (not the E-SSPC's held
``x_ref`` outputs, which are a staircase at the MPC's sample time). Attitude errors are taken
against the H∞ controller's filtered references ``hinf.phi_d`` … (the signal it tracks).

Every metric is taken over a window, and a run that does not cover a metric's window does
not measure it: its values are None and its group (``position``, a disturbance response,
``attitude``) says why under ``unavailable``. The windows: the position window (``[10, 40]``
s for the paper) must lie inside the run; a disturbance response's window is [its step, the
next step or the end of the run), so the step must lie in [start, stop) of the run; the
largest attitude error "after 2 s" needs a run longer than its first 2 s, the steady-state
attitude errors (the mean over the last 1 s) a run at least 1 s long. :func:`window_gap`,
:func:`step_gap`, :func:`settled_gap` and :func:`tail_gap` say whether a run covers each.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .parameters import DisturbanceStep
from .trajectories import Trajectory

ANGLES = ("phi", "theta", "psi")
#: The attitude axis each moment-disturbance channel acts on.
CHANNEL_AXIS = {"dist_tau_phi": "phi", "dist_tau_theta": "theta", "dist_tau_psi": "psi"}
#: Interval of the position metrics (s) and attitude band of the "back within" time (rad).
DEFAULT_WINDOW, DEFAULT_TOLERANCE = (10.0, 40.0), 0.01
#: Band of the 2 % settling time (fraction of the peak deviation), length of the tails
#: averaged for steady-state errors (s), start of the settled attitude after the run's (s).
SETTLE_FRACTION, TAIL_S, SETTLED_AFTER_S = 0.02, 1.0, 2.0
#: Keys of :func:`position_metrics` and :func:`disturbance_response` that hold numbers (None
#: when the run does not cover their window).
POSITION_KEYS = ("rmse_3d_m", "max_3d_m", "rmse_x_m", "max_x_m", "rmse_y_m", "max_y_m",
                 "rmse_z_m", "max_z_m", "final_error_m")
RESPONSE_KEYS = ("peak_rad", "peak_deg", "time_of_peak_s", "time_within_tolerance_s",
                 "settling_time_2pct_s", "steady_state_error_rad")
STEADY_STATE_KEYS = tuple(f"steady_state_error_{a}_rad" for a in ANGLES)


def _slack(t: float) -> float:
    """Rounding allowed when instants are compared (s): the last instant of a run is
    start + n·h, which may differ from the stop time by a few ulps."""
    return 1e-9 * max(1.0, abs(t))


def window_gap(start: float, stop: float, window: tuple[float, float]) -> str:
    """Why a run over [start, stop] does not cover ``window``; "" when it does.

    Parameters
    ----------
    start, stop : float
        The run's first and last instants (s).
    window : (float, float)
        The metric's closed interval (s).

    Returns
    -------
    str
        "" if start ≤ window[0] and window[1] ≤ stop (up to rounding), else one sentence,
        e.g. ``the run ends at 2 s, before the window [10, 40] s starts``.
    """
    w0, w1 = float(window[0]), float(window[1])
    span = f"the window [{w0:g}, {w1:g}] s"
    if stop < w1 - _slack(w1):
        where = "before" if stop < w0 - _slack(w0) else "inside"
        return f"the run ends at {stop:g} s, {where} {span}" + \
            (" starts" if where == "before" else "")
    if start > w0 + _slack(w0):
        return f"the run starts at {start:g} s, after {span} starts"
    return ""


def step_gap(start: float, stop: float, step: DisturbanceStep) -> str:
    """Why a run over [start, stop] has no response window of a disturbance step; "" when
    it has one.

    Parameters
    ----------
    start, stop : float
        The run's first and last instants (s).
    step : DisturbanceStep
        The step (its instant, s, and channel).

    Returns
    -------
    str
        "" if start ≤ step.time < stop, else one sentence.
    """
    if step.time < start:
        return f"the {step.channel} step at {step.time:g} s is before the run's start at " \
            f"{start:g} s"
    if step.time >= stop:
        return f"the run ends at {stop:g} s, before the response to the {step.channel} step " \
            f"at {step.time:g} s"
    return ""


def settled_gap(start: float, stop: float) -> str:
    """Why a run over [start, stop] has no attitude error "after the first 2 s"; "" when
    it has.

    Parameters
    ----------
    start, stop : float
        The run's first and last instants (s).

    Returns
    -------
    str
        "" if the run goes on after start + ``SETTLED_AFTER_S`` (beyond rounding), else
        one sentence.
    """
    after = start + SETTLED_AFTER_S
    if stop <= after + _slack(after):
        return f"the run ends at {stop:g} s, with nothing after its first " \
            f"{SETTLED_AFTER_S:g} s (left out)"
    return ""


def tail_gap(start: float, stop: float) -> str:
    """Why a run over [start, stop] has no steady-state attitude error (the mean over its
    last ``TAIL_S``); "" when it has.

    Parameters
    ----------
    start, stop : float
        The run's first and last instants (s).

    Returns
    -------
    str
        "" if the run lasts at least ``TAIL_S`` (up to rounding), else one sentence.
    """
    if stop - start < TAIL_S - _slack(stop):
        return f"the run lasts {stop - start:g} s, less than the last {TAIL_S:g} s averaged"
    return ""


def attitude_gaps(start: float, stop: float) -> str:
    """The ``unavailable`` entry of the ``attitude`` group of a run over [start, stop]:
    "" when the run covers every attitude metric.

    Parameters
    ----------
    start, stop : float
        The run's first and last instants (s).

    Returns
    -------
    str
        ``key: reason`` for the largest error after 2 s and for the steady-state errors
        the run does not cover, joined by "; ".
    """
    gaps = []
    if settled_gap(start, stop):
        gaps.append(f"max_abs_error_after_2s_rad: {settled_gap(start, stop)}")
    if tail_gap(start, stop):
        gaps.append(f"steady_state_error_*_rad: {tail_gap(start, stop)}")
    return "; ".join(gaps)


def unavailable_position(window: tuple[float, float], reason: str) -> dict:
    """The ``position`` group of a run that does not cover the window.

    Parameters
    ----------
    window : (float, float)
        The window asked for (s), stated as ``window_s``.
    reason : str
        Why (``unavailable``).

    Returns
    -------
    dict
        ``window_s``, every key of :func:`position_metrics` None, and ``unavailable``.
    """
    return {"window_s": [float(window[0]), float(window[1])],
            **dict.fromkeys(POSITION_KEYS), "unavailable": reason}


def unavailable_response(step: DisturbanceStep, reason: str) -> dict:
    """The entry of ``disturbance_responses`` of a step the run has no response window of.

    Parameters
    ----------
    step : DisturbanceStep
        The step (its instant, s, channel and value).
    reason : str
        Why (``unavailable``).

    Returns
    -------
    dict
        ``start_s``, the keys of :func:`disturbance_response` None, ``channel``, ``axis``,
        ``value`` and ``unavailable``.
    """
    return {"start_s": float(step.time), **dict.fromkeys(RESPONSE_KEYS),
            "channel": step.channel, "axis": CHANNEL_AXIS[step.channel], "value": step.value,
            "unavailable": reason}


def reference_positions(trajectory: Trajectory, time: np.ndarray) -> np.ndarray:
    """Reference positions at ``time``, shape (n, 3) (m).

    Parameters
    ----------
    trajectory : Trajectory
        The reference.
    time : array of shape (n,)
        Instants (s).

    Returns
    -------
    array of shape (n, 3)
        Reference (x, y, z) at each instant (m).

    Notes
    -----
    A :class:`~.kernels.CompiledTrajectory` evaluates them in one C call (the same bits).
    """
    from .kernels import CompiledTrajectory  # the kernels import this module's neighbours

    if isinstance(trajectory, CompiledTrajectory):
        return trajectory.positions(time)
    return np.array([trajectory.evaluate(float(t)).position for t in time])


def _integral(time: np.ndarray, values: np.ndarray) -> float:
    """∫ values dt by the rectangle rule over the held intervals [t_k, t_k+1)."""
    return float(np.sum(values[:-1] * np.diff(time)))


def position_metrics(time: np.ndarray, columns: Mapping[str, np.ndarray],
                     trajectory: Trajectory, window: tuple[float, float],
                     plant: str = "plant") -> dict:
    """3-D and per-axis RMSE and maximum of the position error over ``window`` (m).

    Parameters
    ----------
    time : array of shape (n,)
        Sample instants (s).
    columns : mapping
        ``instance.variable`` → array of shape (n,); ``{plant}.x``, ``.y``, ``.z`` (m) are
        read.
    trajectory : Trajectory
        The reference the error is taken against, evaluated at the recorded instants.
    window : (float, float)
        Closed interval of the samples measured (s).
    plant : str
        Instance name of the plant.

    Returns
    -------
    dict
        ``window_s``, ``rmse_3d_m``, ``max_3d_m``, ``rmse_x_m`` … ``max_z_m`` and
        ``final_error_m`` (the 3-D error at the window's last sample).

    Raises
    ------
    ValueError
        No sample lies in the window.
    """
    mask = (time >= window[0] - 1e-12) & (time <= window[1] + 1e-12)
    if not np.any(mask):
        raise ValueError(f"metric window {window} s contains no recorded sample")
    ref = reference_positions(trajectory, time[mask])
    err = np.stack([columns[f"{plant}.{a}"][mask] for a in "xyz"], axis=1) - ref
    norm = np.linalg.norm(err, axis=1)
    result = {"window_s": [float(window[0]), float(window[1])],
              "rmse_3d_m": float(np.sqrt(np.mean(norm**2))), "max_3d_m": float(norm.max())}
    for i, axis in enumerate("xyz"):
        result[f"rmse_{axis}_m"] = float(np.sqrt(np.mean(err[:, i] ** 2)))
        result[f"max_{axis}_m"] = float(np.abs(err[:, i]).max())
    result["final_error_m"] = float(norm[-1])
    return result


def disturbance_response(time: np.ndarray, error: np.ndarray, start: float, end: float,
                         tolerance: float = DEFAULT_TOLERANCE,
                         settle_fraction: float = SETTLE_FRACTION, tail: float = TAIL_S) -> dict:
    """Peak, settling and steady state of one attitude error after a disturbance step.

    Parameters
    ----------
    time, error : arrays
        Time (s) and the error of the disturbed axis (rad).
    start, end : float
        The step's instant and the end of its window (next step or end of run) (s).
    tolerance : float
        Absolute band for ``time_within_tolerance_s`` (rad).
    settle_fraction : float
        Band, as a fraction of the peak deviation, for the 2 % settling time.
    tail : float
        Length of the final part of the window averaged for the steady-state error (s).

    Returns
    -------
    dict
        ``peak_rad``, ``peak_deg``, ``time_of_peak_s`` (after the step),
        ``time_within_tolerance_s`` (first time after which |e| stays ≤ tolerance),
        ``settling_time_2pct_s`` (first time after which |e − e_ss| stays within the band),
        ``steady_state_error_rad`` (mean e over the tail). Times are NaN if never reached.
    """
    mask = (time >= start - 1e-12) & (time < end - 1e-12)
    t, e = time[mask] - start, error[mask]
    k_peak = int(np.argmax(np.abs(e)))
    peak = float(abs(e[k_peak]))
    steady = float(np.mean(e[t >= t[-1] - tail]))

    def stays_within(band: np.ndarray) -> float:
        outside = np.nonzero(~band)[0]
        if outside.size == 0:
            return 0.0
        last = outside[-1]
        return float(t[last + 1]) if last + 1 < t.size else math.nan

    return {"start_s": float(start), "peak_rad": peak, "peak_deg": math.degrees(peak),
            "time_of_peak_s": float(t[k_peak]),
            "time_within_tolerance_s": stays_within(np.abs(e) <= tolerance),
            "settling_time_2pct_s": stays_within(
                np.abs(e - steady) <= settle_fraction * abs(peak - steady)),
            "steady_state_error_rad": steady}


def tracking_metrics(time: np.ndarray, columns: Mapping[str, np.ndarray],
                     trajectory: Trajectory,
                     disturbances: Sequence[DisturbanceStep] = (),
                     window: tuple[float, float] = DEFAULT_WINDOW,
                     tolerance: float = DEFAULT_TOLERANCE,
                     plant: str = "plant", mpc: str = "mpc", hinf: str = "hinf") -> dict:
    """All tracking metrics of a run, as a JSON-ready dict.

    Parameters
    ----------
    time : array of shape (n,)
        Sample instants (s), n ≥ 2.
    columns : mapping
        ``instance.variable`` → array of shape (n,).
    trajectory : Trajectory
        The reference that was flown.
    disturbances : sequence of DisturbanceStep
        Steps whose responses are measured (moment steps on the axis they act on).
    window : (float, float)
        Interval of the position metrics (s); the run must cover it (else the position
        metrics are unavailable, never taken over a part of it).
    tolerance : float
        Attitude error band for the "back within" time (rad).
    plant, mpc, hinf : str
        Instance names.

    Returns
    -------
    dict
        ``position`` (:func:`position_metrics`), ``disturbance_responses`` (one
        :func:`disturbance_response` per moment step in time order, with its channel, axis
        and value), ``attitude`` (largest attitude error after the first 2 s and the mean
        error of each angle over the last second, rad) and ``effort`` (∫U1² dt in N²·s and
        ∫‖τ‖² dt in N²·m²·s). A metric whose window the run does not cover is None, and
        its group has ``unavailable``: the reason (module docstring).
    """
    time = np.asarray(time, dtype=float)
    t0, t1 = float(time[0]), float(time[-1])
    att_err = {a: columns[f"{hinf}.{a}_d"] - columns[f"{plant}.{a}"] for a in ANGLES}
    gap = window_gap(t0, t1, window)
    if not gap and not np.any((time >= window[0] - 1e-12) & (time <= window[1] + 1e-12)):
        gap = f"no recorded sample in the window [{window[0]:g}, {window[1]:g}] s"
    result = {"position": unavailable_position(window, gap) if gap else
              position_metrics(time, columns, trajectory, window, plant)}
    moment = sorted((d for d in disturbances if d.channel in CHANNEL_AXIS),
                    key=lambda d: d.time)
    inside = [i for i, d in enumerate(moment) if not step_gap(t0, t1, d)]
    responses: list[dict] = [unavailable_response(d, step_gap(t0, t1, d)) for d in moment]
    for k, i in enumerate(inside):
        d = moment[i]
        end = moment[inside[k + 1]].time if k + 1 < len(inside) else t1 + 1e-9
        if not np.any((time >= d.time - 1e-12) & (time < end - 1e-12)):
            responses[i] = unavailable_response(
                d, f"no recorded sample in the response window [{d.time:g}, {end:g}) s")
            continue
        axis = CHANNEL_AXIS[d.channel]
        response = disturbance_response(time, att_err[axis], d.time, end, tolerance)
        response.update(channel=d.channel, axis=axis, value=d.value)
        responses[i] = response
    result["disturbance_responses"] = responses
    tail = time >= time[-1] - TAIL_S
    settled = time >= min(time[0] + SETTLED_AFTER_S, time[-1])
    result["attitude"] = {
        "max_abs_error_after_2s_rad": None if settled_gap(t0, t1) else
        float(max(np.abs(att_err[a][settled]).max() for a in ANGLES)),
        **{f"steady_state_error_{a}_rad": None if tail_gap(t0, t1) else
           float(np.mean(att_err[a][tail])) for a in ANGLES},
    }
    if attitude_gaps(t0, t1):
        result["attitude"]["unavailable"] = attitude_gaps(t0, t1)
    tau2 = sum(columns[f"{hinf}.tau_{a}"] ** 2 for a in ANGLES)
    result["effort"] = {"integral_U1_squared_N2s": _integral(time, columns[f"{mpc}.U1"] ** 2),
                        "integral_tau_squared_N2m2s": _integral(time, tau2)}
    return result


def _cell(value, form: str) -> str:
    """A number of the table, or "n/a" for a metric the run does not cover."""
    return "n/a" if value is None else format(value, form)


def tracking_table(metrics_by_case: Mapping[str, dict]) -> str:
    """A Markdown table of the headline metrics, one row per case.

    Parameters
    ----------
    metrics_by_case : mapping
        Case label → the dict :func:`tracking_metrics` returns.

    Returns
    -------
    str
        Columns: 3-D RMSE and maximum (m), the attitude peak of each disturbance response
        (deg), the time back within the attitude tolerance (s; the header names the
        default 0.01 rad) and the largest steady-state attitude error of the responses
        (rad; ``n/a`` without a measured response). A metric the run does not cover is
        ``n/a``, and a line after the table gives each reason (``case: position over
        [10, 40] s unavailable: …``).
    """
    header = ("| case | RMSE 3-D (m) | max 3-D (m) | attitude peaks (deg) | back within "
              "0.01 rad (s) | steady-state attitude error (rad) |")
    lines, notes = [header, "|---|---|---|---|---|---|"], []
    for case, m in metrics_by_case.items():
        pos, resp = m["position"], m["disturbance_responses"]
        peaks = ", ".join(f"{r['axis']} {_cell(r['peak_deg'], '.2f')}" for r in resp)
        back = ", ".join(_cell(r["time_within_tolerance_s"], ".3f") for r in resp)
        measured = [abs(r["steady_state_error_rad"]) for r in resp
                    if r["steady_state_error_rad"] is not None]
        steady = max(measured) if measured else None
        lines.append(f"| {case} | {_cell(pos['rmse_3d_m'], '.4f')} | "
                     f"{_cell(pos['max_3d_m'], '.4f')} | {peaks} | {back} | "
                     f"{_cell(steady, '.1e')} |")
        if "unavailable" in pos:
            window = pos["window_s"]
            notes.append(f"{case}: position over [{window[0]:g}, {window[1]:g}] s "
                         f"unavailable: {pos['unavailable']}")
        for r in resp:
            if "unavailable" in r:
                notes.append(f"{case}: {r['axis']} response to the step at {r['start_s']:g} s "
                             f"unavailable: {r['unavailable']}")
        if "unavailable" in m.get("attitude", {}):
            notes.append(f"{case}: attitude unavailable: {m['attitude']['unavailable']}")
    return "\n".join(lines + notes)
