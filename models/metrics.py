"""Tracking metrics of a recorded run.

A run is a time vector (s) and columns named ``instance.variable`` (the FMU variable names
docs/fmus.md lists), from the
in-process loop or from a co-simulation's results table. Position errors are taken against
the reference trajectory evaluated at the recorded instants (not the E-SSPC's held
``x_ref`` outputs, which are a staircase at the MPC's sample time). Attitude errors are taken
against the H∞ controller's filtered references ``hinf.phi_d`` … (the signal it tracks).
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
    """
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
        Sample instants (s).
    columns : mapping
        ``instance.variable`` → array of shape (n,).
    trajectory : Trajectory
        The reference that was flown.
    disturbances : sequence of DisturbanceStep
        Steps whose responses are measured (moment steps on the axis they act on).
    window : (float, float)
        Interval of the position metrics (s); clipped to the run.
    tolerance : float
        Attitude error band for the "back within" time (rad).
    plant, mpc, hinf : str
        Instance names.

    Returns
    -------
    dict
        ``position`` (:func:`position_metrics`), ``disturbance_responses`` (one
        :func:`disturbance_response` per moment step, with its channel, axis and value),
        ``attitude`` (largest attitude error after the first 2 s and the mean error of
        each angle over the last second, rad) and ``effort`` (∫U1² dt in N²·s and
        ∫‖τ‖² dt in N²·m²·s).
    """
    time = np.asarray(time, dtype=float)
    window = (max(window[0], float(time[0])), min(window[1], float(time[-1])))
    if window[0] >= window[1]:  # a run shorter than the window: measure all of it
        window = (float(time[0]), float(time[-1]))
    att_err = {a: columns[f"{hinf}.{a}_d"] - columns[f"{plant}.{a}"] for a in ANGLES}
    result = {"position": position_metrics(time, columns, trajectory, window, plant)}
    steps = sorted((d for d in disturbances if d.channel in CHANNEL_AXIS
                    and time[0] <= d.time < time[-1]), key=lambda d: d.time)
    responses = []
    for i, d in enumerate(steps):
        end = steps[i + 1].time if i + 1 < len(steps) else float(time[-1]) + 1e-9
        axis = CHANNEL_AXIS[d.channel]
        response = disturbance_response(time, att_err[axis], d.time, end, tolerance)
        response.update(channel=d.channel, axis=axis, value=d.value)
        responses.append(response)
    result["disturbance_responses"] = responses
    tail = time >= time[-1] - TAIL_S
    settled = time >= min(time[0] + SETTLED_AFTER_S, time[-1])
    result["attitude"] = {
        "max_abs_error_after_2s_rad": float(max(np.abs(att_err[a][settled]).max()
                                                for a in ANGLES)),
        **{f"steady_state_error_{a}_rad": float(np.mean(att_err[a][tail])) for a in ANGLES},
    }
    tau2 = sum(columns[f"{hinf}.tau_{a}"] ** 2 for a in ANGLES)
    result["effort"] = {"integral_U1_squared_N2s": _integral(time, columns[f"{mpc}.U1"] ** 2),
                        "integral_tau_squared_N2m2s": _integral(time, tau2)}
    return result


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
        default 0.01 rad) and the largest steady-state attitude error (rad).
    """
    header = ("| case | RMSE 3-D (m) | max 3-D (m) | attitude peaks (deg) | back within "
              "0.01 rad (s) | steady-state attitude error (rad) |")
    lines = [header, "|---|---|---|---|---|---|"]
    for case, m in metrics_by_case.items():
        pos, resp = m["position"], m["disturbance_responses"]
        peaks = ", ".join(f"{r['axis']} {r['peak_deg']:.2f}" for r in resp)
        back = ", ".join(f"{r['time_within_tolerance_s']:.3f}" for r in resp)
        steady = max(abs(r["steady_state_error_rad"]) for r in resp) if resp else 0.0
        lines.append(f"| {case} | {pos['rmse_3d_m']:.4f} | {pos['max_3d_m']:.4f} | {peaks} | "
                     f"{back} | {steady:.1e} |")
    return "\n".join(lines)
