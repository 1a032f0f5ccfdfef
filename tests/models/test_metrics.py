"""Tracking metrics on signals whose answers are known in closed form."""

import math

import numpy as np
import pytest

from quadcosim.models.metrics import disturbance_response, position_metrics, tracking_metrics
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


def test_a_run_shorter_than_the_window_is_measured_whole():
    t = np.linspace(0, 0.4, 401)
    zeros = np.zeros_like(t)
    cols = {f"plant.{a}": zeros for a in ("x", "y", "phi", "theta", "psi")}
    cols |= {"plant.z": np.full_like(t, 1.1)}
    cols |= {f"hinf.{a}_d": zeros for a in ("phi", "theta", "psi")}
    cols |= {"mpc.U1": zeros, "hinf.tau_phi": zeros, "hinf.tau_theta": zeros,
             "hinf.tau_psi": zeros}
    m = tracking_metrics(t, cols, Hover(0, 0, 1), window=(10, 40))
    assert m["position"]["window_s"] == [0.0, 0.4]
    assert m["position"]["rmse_3d_m"] == pytest.approx(0.1)
    assert m["attitude"]["max_abs_error_after_2s_rad"] == 0.0
