"""Tracking metrics on signals whose answers are known in closed form."""

import math

import numpy as np
import pytest

from quadcosim.models.metrics import (
    POSITION_KEYS,
    RESPONSE_KEYS,
    STEADY_STATE_KEYS,
    disturbance_response,
    position_metrics,
    settled_gap,
    step_gap,
    tail_gap,
    tracking_metrics,
    tracking_table,
    window_gap,
)
from quadcosim.models.parameters import DisturbanceStep
from quadcosim.models.trajectories import Hover


def test_disturbance_response_of_a_known_pulse():
    t = np.arange(0, 10, 1e-3)
    tau = 0.2
    e = np.where(t >= 2, 0.05 * (t - 2) / tau * np.exp(1 - (t - 2) / tau), 0.0)  # peak 0.05 at τ
    r = disturbance_response(t, e, 2.0, 10.0, tolerance=0.01)
    assert r["peak_rad"] == pytest.approx(0.05, rel=1e-6)
    assert r["time_of_peak_s"] == pytest.approx(tau, abs=1e-3)
    # x e^{1−x} = 0.2 for x > 1 (tolerance 0.01 = 0.2 peak) and 0.02 (2 % band)
    from scipy.optimize import brentq
    x_tol = brentq(lambda x: x * math.exp(1 - x) - 0.2, 1, 20)
    x_2pct = brentq(lambda x: x * math.exp(1 - x) - 0.02, 1, 20)
    assert r["time_within_tolerance_s"] == pytest.approx(x_tol * tau, abs=2e-3)
    assert r["settling_time_2pct_s"] == pytest.approx(x_2pct * tau, abs=2e-3)
    assert abs(r["steady_state_error_rad"]) < 1e-10


def test_never_settling_gives_nan():
    t = np.arange(0, 5, 1e-3)
    r = disturbance_response(t, 0.1 * np.sin(10 * t), 0.0, 5.0)
    assert math.isnan(r["time_within_tolerance_s"])


def test_position_metrics_constant_offset():
    t = np.linspace(0, 20, 2001)
    cols = {"plant.x": np.full_like(t, 0.3), "plant.y": np.full_like(t, 0.4),
            "plant.z": np.full_like(t, 1.0)}
    m = position_metrics(t, cols, Hover(0, 0, 1), (10, 20))
    assert m["rmse_3d_m"] == pytest.approx(0.5)
    assert m["max_3d_m"] == pytest.approx(0.5)
    assert m["rmse_x_m"] == pytest.approx(0.3)


def test_tracking_metrics_effort_integrals():
    t = np.linspace(0, 4, 4001)
    zeros = np.zeros_like(t)
    cols = {f"plant.{a}": zeros for a in ("x", "y", "z", "phi", "theta", "psi")}
    cols |= {f"hinf.{a}_d": zeros for a in ("phi", "theta", "psi")}
    cols |= {"mpc.U1": np.full_like(t, 2.0), "hinf.tau_phi": np.full_like(t, 0.5),
             "hinf.tau_theta": zeros, "hinf.tau_psi": zeros}
    m = tracking_metrics(t, cols, Hover(0, 0, 0), [DisturbanceStep(1.0, "dist_tau_phi", 1.0)],
                         window=(0, 4))
    assert m["effort"]["integral_U1_squared_N2s"] == pytest.approx(16.0)
    assert m["effort"]["integral_tau_squared_N2m2s"] == pytest.approx(1.0)
    assert m["disturbance_responses"][0]["peak_rad"] == 0.0


def _hover_run(stop: float, z: float = 1.1) -> tuple[np.ndarray, dict]:
    """A run at rest over [0, stop] s, 1 ms apart, ``z - 1`` m above a hover at 1 m."""
    t = np.linspace(0, stop, int(round(stop * 1000)) + 1)
    zeros = np.zeros_like(t)
    cols = {f"plant.{a}": zeros for a in ("x", "y", "phi", "theta", "psi")}
    cols |= {"plant.z": np.full_like(t, z)}
    cols |= {f"hinf.{a}_d": zeros for a in ("phi", "theta", "psi")}
    cols |= {"mpc.U1": zeros, "hinf.tau_phi": zeros, "hinf.tau_theta": zeros,
             "hinf.tau_psi": zeros}
    return t, cols


def test_a_run_that_ends_before_the_window_has_no_position_metrics():
    t, cols = _hover_run(0.4)
    m = tracking_metrics(t, cols, Hover(0, 0, 1), window=(10, 40))
    position = m["position"]
    assert position["window_s"] == [10.0, 40.0]  # the window asked for, not a part of it
    assert all(position[k] is None for k in POSITION_KEYS)
    assert position["unavailable"] == "the run ends at 0.4 s, before the window [10, 40] s starts"
    assert m["attitude"] == {
        "max_abs_error_after_2s_rad": None, **dict.fromkeys(STEADY_STATE_KEYS),
        "unavailable": "max_abs_error_after_2s_rad: the run ends at 0.4 s, with nothing after "
                       "its first 2 s (left out); steady_state_error_*_rad: the run lasts 0.4 "
                       "s, less than the last 1 s averaged"}
    assert m["effort"]["integral_U1_squared_N2s"] == 0.0  # the whole run: always measured


def test_a_run_that_ends_inside_the_window_has_no_position_metrics():
    t, cols = _hover_run(12.0)
    m = tracking_metrics(t, cols, Hover(0, 0, 1), window=(10, 40))
    assert m["position"]["rmse_3d_m"] is None
    assert m["position"]["unavailable"] == "the run ends at 12 s, inside the window [10, 40] s"
    assert "unavailable" not in m["attitude"]
    covered = tracking_metrics(t, cols, Hover(0, 0, 1), window=(10, 12))
    assert covered["position"]["rmse_3d_m"] == pytest.approx(0.1)
    assert "unavailable" not in covered["position"]


def test_a_step_after_the_end_of_the_run_has_an_unavailable_response():
    t, cols = _hover_run(3.0)
    steps = [DisturbanceStep(5.0, "dist_tau_theta", 1.0), DisturbanceStep(1.0, "dist_tau_phi", 1.0)]
    m = tracking_metrics(t, cols, Hover(0, 0, 1), steps, window=(0, 3))
    first, late = m["disturbance_responses"]  # in time order
    assert first["axis"] == "phi" and first["peak_rad"] == 0.0 and "unavailable" not in first
    assert late == {"start_s": 5.0, **dict.fromkeys(RESPONSE_KEYS), "channel": "dist_tau_theta",
                    "axis": "theta", "value": 1.0,
                    "unavailable": "the run ends at 3 s, before the response to the "
                                   "dist_tau_theta step at 5 s"}
    table = tracking_table({"short": m})
    assert "| short | 0.1000 | 0.1000 | phi 0.00, theta n/a | 0.000, n/a | 0.0e+00 |" in table
    assert table.endswith("short: theta response to the step at 5 s unavailable: the run ends "
                          "at 3 s, before the response to the dist_tau_theta step at 5 s")


def test_coverage_of_each_window():
    assert window_gap(0.0, 40.0, (10.0, 40.0)) == ""
    assert window_gap(0.0, 40.0 - 1e-12, (10.0, 40.0)) == ""  # rounding of start + n·h
    assert window_gap(12.0, 40.0, (10.0, 40.0)) == \
        "the run starts at 12 s, after the window [10, 40] s starts"
    assert settled_gap(0.0, 2.001) == "" and settled_gap(1.0, 3.0) != ""
    assert tail_gap(0.0, 1.0) == "" and tail_gap(0.0, 0.999) != ""
    step = DisturbanceStep(2.0, "dist_tau_psi", 0.5)
    assert step_gap(0.0, 2.001, step) == "" and step_gap(0.0, 2.0, step) != ""
    assert step_gap(3.0, 5.0, step) == "the dist_tau_psi step at 2 s is before the run's " \
        "start at 3 s"
