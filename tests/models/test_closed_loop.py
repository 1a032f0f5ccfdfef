"""The paper's claims, in numbers, on the in-process closed loop (nominal and ±20 % inertia)."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.metrics import tracking_metrics
from quadcosim.models.parameters import (
    DisturbanceStep,
    ESSPCParameters,
    ParameterError,
    enhanced_esspc_parameters,
)
from quadcosim.models.trajectories import FigureEight, Helix, Waypoints, circle

#: The paper's loop with the plant's inertia scaled (the commands run the same cases from
#: scenarios/paper*.toml: tests/orchestrator/test_paper.py checks they are these).
INERTIA_SCALES = {"nominal": 1.0, "inertia +20%": 1.2, "inertia -20%": 0.8}


def inertia_variant(label: str) -> ClosedLoopConfig:
    return ClosedLoopConfig(plant=ClosedLoopConfig().plant.with_inertia_scale(
        INERTIA_SCALES[label]))


@pytest.fixture(scope="module")
def paper_runs():
    runs = {}
    for label in INERTIA_SCALES:
        config = inertia_variant(label)
        result = simulate(config)
        runs[label] = (result, tracking_metrics(result.time, result.columns, config.trajectory,
                                                config.disturbances))
    return runs


@pytest.mark.parametrize("label", ["nominal", "inertia +20%", "inertia -20%"])
def test_paper_claims_perfect_tracking_and_rejection(paper_runs, label):
    result, m = paper_runs[label]
    assert m["position"]["rmse_3d_m"] <= 0.05
    assert m["position"]["max_3d_m"] <= 0.15
    assert [r["axis"] for r in m["disturbance_responses"]] == ["psi", "phi", "theta"]
    for r in m["disturbance_responses"]:
        assert r["peak_deg"] < 3.0
        assert r["time_within_tolerance_s"] < 2.0
        assert abs(r["steady_state_error_rad"]) < 1e-5


def test_disturbances_really_act(paper_runs):
    result, m = paper_runs["nominal"]
    peaks = [r["peak_rad"] for r in m["disturbance_responses"]]
    # a 1 N·m step on roll peaks near ω_u² d · max of the impulse response of 1/(s²+k_d s+k_i)
    t = np.linspace(0, 1, 100001)
    impulse = np.exp(-8.660254 * t) * np.sin(5 * t) / 5
    assert peaks[1] == pytest.approx(0.49 * 1.0 * impulse.max(), rel=0.05)
    i15 = np.searchsorted(result.time, 15.0)
    assert result["hinf.tau_phi"][i15 + 3000] == pytest.approx(-1.0, abs=0.01)


def test_inertia_variants_use_the_nominal_controller(paper_runs):
    for label, scale in (("inertia +20%", 1.2), ("inertia -20%", 0.8)):
        config = inertia_variant(label)
        assert config.plant.Ixx == pytest.approx(0.004 * scale)
        assert config.hinf.Ixx == 0.004
    a, b = paper_runs["nominal"][0], paper_runs["inertia +20%"][0]
    assert np.abs(a["hinf.tau_phi"] - b["hinf.tau_phi"]).max() > 1e-3


def test_sample_time_must_be_a_multiple_of_the_step():
    with pytest.raises(ParameterError, match="sample_time"):
        simulate(ClosedLoopConfig(esspc=ESSPCParameters(sample_time=0.0105), stop_time=1.0))


# -- enhanced tracking mode (docs/tracking.md) ------------------------------------------------

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
ENHANCED = enhanced_esspc_parameters()
ENHANCED_PATHS = {
    # path: (trajectory, documented RMSE and max over [10, 40] s in m)
    "helix": (Helix(), 0.0045, 0.0173),
    "figure-eight": (FigureEight(1.5, 0.6, 1.5, 0.0), 0.0052, 0.0196),
    "circle": (circle(1.0, 1.0, 1.0, 0.0), 0.0052, 0.0193),
    "slalom": (Waypoints.from_csv_text((SCENARIOS / "tracking" / "slalom.csv").read_text()),
               0.0050, 0.0171),
}


@pytest.fixture(scope="module")
def enhanced_runs():
    runs = {}
    for name, (trajectory, _, _) in ENHANCED_PATHS.items():
        config = ClosedLoopConfig(esspc=ENHANCED, trajectory=trajectory)
        result = simulate(config)
        runs[name] = tracking_metrics(result.time, result.columns, trajectory,
                                      config.disturbances)
    return runs


@pytest.mark.parametrize("name", ENHANCED_PATHS)
def test_enhanced_mode_tracks_to_the_documented_centimetres(enhanced_runs, name):
    """Issue 13's claims: figure-eight and a path of ours with peak acceleration ≥ 1 m/s²
    ≤ 0.03 m RMSE and ≤ 0.06 m max over [10, 40] s, the helix ≤ 0.01 m; the paper's moment
    steps included. And the numbers docs/tracking.md states."""
    _, rmse, peak = ENHANCED_PATHS[name]
    position = enhanced_runs[name]["position"]
    assert position["rmse_3d_m"] <= (0.01 if name == "helix" else 0.03)
    assert position["max_3d_m"] <= 0.06
    assert position["rmse_3d_m"] == pytest.approx(rmse, abs=5e-5)
    assert position["max_3d_m"] == pytest.approx(peak, abs=5e-5)
    # the attitude loop is the paper's: same rejection of the moment steps
    for response in enhanced_runs[name]["disturbance_responses"]:
        assert response["peak_deg"] < 1.2 and abs(response["steady_state_error_rad"]) < 1e-5


def test_the_slalom_and_the_figure_eight_need_at_least_1_m_s2():
    for name in ("figure-eight", "slalom", "circle"):
        trajectory = ENHANCED_PATHS[name][0]
        peak = max(np.linalg.norm(trajectory.evaluate(t).acceleration)
                   for t in np.arange(10.0, 40.0, 0.005))
        assert peak >= 1.0 - 1e-9, name


def test_enhanced_parameters_are_those_of_the_scenario_files():
    from quadcosim.fmus.esspc_fmu import build_model
    from quadcosim.paper.project import load

    files = [SCENARIOS / "enhanced.toml", *sorted((SCENARIOS / "tracking").glob("*-enhanced.toml")),
             *sorted((SCENARIOS / "limits").glob("*.toml"))]
    for path in files:
        scenario = load(path)
        mpc = scenario.instances["mpc"]
        values = {name: mpc.parameters.get(name, var.start) for name, var in mpc.variables.items()}
        params = build_model(values).params
        if path.name == "paper-rotor.toml":
            assert params == ESSPCParameters(), path
            continue
        if path.name.startswith("step-rotor-qp"):
            params = dataclasses.replace(params, constrained=False, U1_min=0.0, U1_max=16.0,
                                         max_tilt=1.5)
        assert params == ENHANCED, path


def test_wind_in_process_and_wrong_combinations():
    from quadcosim.models.wind import WindParameters

    wind = WindParameters(mean=(1.0, 0.0, 0.0), sigma=(0.3, 0.3, 0.1), seed=1)
    result = simulate(ClosedLoopConfig(esspc=ENHANCED, wind=wind, stop_time=2.0))
    w = [result[f"wind.wind_{a}"][0] for a in "xyz"]  # the vehicle starts at rest
    assert result["wind.dist_fx"][0] == pytest.approx(0.5 * 1.225 * 0.04 * math.hypot(*w) * w[0],
                                                      rel=1e-12)
    with pytest.raises(ParameterError, match="dist_fx"):
        simulate(ClosedLoopConfig(wind=wind, stop_time=1.0,
                                  disturbances=(DisturbanceStep(0.5, "dist_fx", 1.0),)))
    with pytest.raises(ParameterError, match="rotor mode"):
        simulate(ClosedLoopConfig(stop_time=1.0,
                                  disturbances=(DisturbanceStep(0.5, "rotor_efficiency_2", 0.),)))


def test_a_lost_rotor_loses_control_and_a_half_rotor_does_not():
    from quadcosim.models.parameters import HinfParameters, RotorLimits

    small = (DisturbanceStep(5.0, "dist_tau_psi", 0.05), DisturbanceStep(15.0, "dist_tau_phi", 0.1),
             DisturbanceStep(25.0, "dist_tau_theta", 0.1))
    base = dict(esspc=ENHANCED, rotor_limits=RotorLimits(), stop_time=22.0,
                hinf=HinfParameters(torque_limits=True, anti_windup=True))
    half = simulate(ClosedLoopConfig(disturbances=small[:2] + (
        DisturbanceStep(20.0, "rotor_efficiency_1", 0.5),), **base))
    metrics = tracking_metrics(half.time, half.columns, Helix(), (), window=(20.0, 22.0))
    assert metrics["position"]["max_3d_m"] < 0.05
    with pytest.raises(FloatingPointError, match=r"diverged at t = 20\.\d"):
        simulate(ClosedLoopConfig(disturbances=small[:2] + (
            DisturbanceStep(20.0, "rotor_efficiency_1", 0.0),), **base))
