"""The new FMU variables and the wind FMU: the FMUs equal their models stepped directly, each
adapter's build_model maps every parameter to its own field, and the enhanced mode and the
wind co-simulated through the orchestrator equal the in-process loop."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from quadcosim.fmus import esspc_fmu, hinf_fmu, plant_fmu, wind_fmu
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.esspc import ESSPCController as ESSPCModel
from quadcosim.models.parameters import (
    ESSPCParameters,
    HinfParameters,
    InitialState,
    QuadrotorParameters,
    RotorLimits,
    enhanced_esspc_parameters,
)
from quadcosim.models.trajectories import Helix
from quadcosim.models.wind import WindModel, WindParameters, low_altitude_turbulence

from ..conftest import simulate as simulate_file
from .test_fmus import STATE, helix_inputs

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
ADAPTERS = {"QuadrotorPlant": plant_fmu, "ESSPCController": esspc_fmu,
            "HinfAttitudeController": hinf_fmu, "WindDisturbance": wind_fmu}


def defaults(module) -> dict:
    return {v.name: v.start for v in module.PARAMETERS}


def test_build_model_with_the_start_values_gives_the_default_models():
    plant = plant_fmu.build_model(defaults(plant_fmu))
    assert plant.params == QuadrotorParameters() and plant.mixer is None
    assert plant.state == InitialState().as_tuple()
    mpc = esspc_fmu.build_model(defaults(esspc_fmu))
    assert mpc.params == ESSPCParameters() and mpc.trajectory == Helix()
    hinf = hinf_fmu.build_model(defaults(hinf_fmu))
    assert hinf.params == HinfParameters() and hinf.step == 1e-3
    wind = wind_fmu.build_model(defaults(wind_fmu))
    assert wind.params == WindParameters() and wind.step == 1e-3


def _field_values(model) -> list:
    """Every scalar a model was built from, flattened in a fixed order (the mixer's arm
    length is the plant's l, not a value of its own)."""
    objects = [model.params] + [getattr(model, n) for n in ("trajectory",)
                                if getattr(model, n, None) is not None]
    mixer = getattr(model, "mixer", None)
    if mixer is not None:
        objects.append(mixer.limits)
    values = []
    for obj in objects:
        for field in dataclasses.fields(obj):
            value = getattr(obj, field.name)
            values += list(value) if isinstance(value, tuple) else [value]
    if mixer is not None:
        values += list(mixer.efficiency)
    steps = [getattr(model, n) for n in ("step", "internal_step")
             if isinstance(getattr(model, n, None), float)]
    return values + list(getattr(model, "state", ())) + steps


@pytest.mark.parametrize("name", list(ADAPTERS))
def test_build_model_maps_each_parameter_to_a_field_of_its_own(name):
    """Change one parameter at a time: exactly one value of the built model changes, to the
    new value (a positional mix-up of two fields would move two)."""
    module = ADAPTERS[name]
    base_values = defaults(module)
    if name == "QuadrotorPlant":
        base_values["rotor_mode"] = True
    base = _field_values(module.build_model(base_values))
    for var in module.PARAMETERS:
        if var.type not in ("Real", "Integer") or var.name == "waypoints_file":
            continue
        new = var.start * 0.9 + 0.001 if var.type == "Real" else var.start + 1
        if var.name.startswith("rotor_efficiency"):
            new = 0.5
        if var.name in ("Nu_z", "Nu_xy"):
            new = var.start - 1
        changed = _field_values(module.build_model({**base_values, var.name: new}))
        moved = [(a, b) for a, b in zip(base, changed) if a != b]
        if var.name == "sample_time" and name != "HinfAttitudeController":
            moved = moved[:1]  # also discretises the model: the parameter itself moved first
        assert len(moved) == 1 and moved[0][1] == pytest.approx(new), (var.name, moved)


def test_wind_fmu_alone_equals_the_model(extracted):
    h, n = 1e-3, 3000
    params = dict(mean_wind_x=2.0, mean_wind_y=-1.0, sigma_u=0.8, sigma_v=0.6, sigma_w=0.3,
                  scale_length_u=12.0, scale_length_v=12.0, scale_length_w=3.0,
                  turbulence_airspeed=2.2, seed=77, gust_start=1.0, gust_duration=1.0,
                  gust_z=1.5, linear_drag_x=0.1)
    times = np.arange(n + 1) * h
    table = np.zeros(n + 1, dtype=[("time", float), ("vx", float), ("vy", float), ("vz", float)])
    table["time"], table["vx"], table["vz"] = times, 0.5 * np.sin(times), 0.1
    outputs = ["dist_fx", "dist_fy", "dist_fz", "wind_x", "wind_y", "wind_z"]
    result = simulate_fmu(str(extracted["WindDisturbance"]), stop_time=n * h, step_size=h,
                          output_interval=h, input=table, output=outputs,
                          start_values=params)
    model = wind_fmu.build_model({**defaults(wind_fmu), **params})
    assert isinstance(model, WindModel)
    for k in range(n):
        air = model.sample(k * h, (table["vx"][k], table["vy"][k], table["vz"][k]))
        got = [result[k + 1][o] for o in outputs]  # FMPy records after doStep(t_k, h)
        np.testing.assert_allclose(got, [*air["force"], *air["wind"]], rtol=0, atol=1e-12)


def test_enhanced_esspc_fmu_alone_equals_the_model(extracted):
    T = 0.1
    n = 60
    table = helix_inputs(np.arange(n + 1) * T)
    outputs = ["U1", "phi_ref", "theta_ref", "psi_ref", "ux", "uy"]
    enhanced = enhanced_esspc_parameters()
    start = {"sample_time": T, "N2_z": 14, "Nu_z": 14, "N2_xy": 14, "Nu_xy": 14,
             "feedforward_lead": 0.1, "disturbance_observer": True,
             "observer_time_constant": 0.3}
    result = simulate_fmu(str(extracted["ESSPCController"]), stop_time=n * T, step_size=T,
                          output_interval=T, input=table, output=outputs, start_values=start)
    model = ESSPCModel(enhanced, Helix())
    for k in range(n):
        out = model.compute(k * T, [table[k][s] for s in STATE])
        got = [result[k + 1][o] for o in outputs]
        np.testing.assert_allclose(got, [out.U1, out.phi_ref, out.theta_ref, out.psi_ref,
                                         out.ux, out.uy], rtol=0, atol=1e-12)


def test_torque_limited_hinf_fmu_alone_equals_the_model(extracted):
    from quadcosim.models.hinf import HinfAttitudeController as HinfModel

    h, n = 1e-3, 1500
    names = ["phi_ref", "theta_ref", "psi_ref", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
    table = np.zeros(n + 1, dtype=[("time", float)] + [(s, float) for s in names])
    table["time"] = np.arange(n + 1) * h
    table["psi_ref"], table["phi_ref"] = 1.0, 0.3
    table["phi"] = 0.05 * np.sin(3 * table["time"])
    outputs = ["tau_phi", "tau_theta", "tau_psi", "int_e_psi"]
    start = {"torque_limits": True, "anti_windup": True, "tau_max_psi": 0.05}
    result = simulate_fmu(str(extracted["HinfAttitudeController"]), stop_time=n * h, step_size=h,
                          output_interval=h, input=table, output=outputs, start_values=start)
    model = HinfModel(HinfParameters(torque_limits=True, anti_windup=True,
                                     tau_max=(0.7, 0.7, 0.05)), h)
    for k in range(n):
        r = table[k]
        integral = model.integral[2]
        tau = model.compute(tuple(r[s] for s in names[:3]), tuple(r[s] for s in names[3:6]),
                            tuple(r[s] for s in names[6:]))
        got = [result[k + 1][o] for o in outputs]
        np.testing.assert_allclose(got, [*tau, integral], rtol=0, atol=1e-12)
    assert max(abs(result["tau_psi"])) == pytest.approx(0.05)


def test_enhanced_mode_in_wind_cosimulated_equals_the_in_process_loop(fmus):
    """scenarios/tracking/helix-wind-enhanced.toml for 3 s (the gust moved to 1 s) through the
    FMUs and the orchestrator against models.closed_loop.simulate: equal bit for bit."""
    outcome = simulate_file(SCENARIOS / "tracking" / "helix-wind-enhanced.toml",
                            ["stop_time=3.0", "wind.gust_start=1.0"])
    wind = WindParameters(mean=(2.0, 0.0, 0.0), airspeed=2.0, seed=8785, gust_start=1.0,
                          gust_duration=2.0, gust_amplitude=(0.0, 2.0, 0.0),
                          **low_altitude_turbulence(1.5, 4.0))
    ref = simulate(ClosedLoopConfig(esspc=enhanced_esspc_parameters(), wind=wind,
                                    stop_time=3.0))
    for column in ["plant." + s for s in STATE] + ["mpc.U1", "hinf.tau_phi", "wind.dist_fx",
                                                    "wind.dist_fy", "wind.wind_z"]:
        assert np.array_equal(outcome.columns[column], ref[column]), column


def test_rotor_fault_cosimulated_equals_the_in_process_loop(tmp_path):
    """A rotor-efficiency event through the orchestrator (a tunable parameter the master sets)
    and in-process, with saturated H∞ moments and anti-windup: equal bit for bit."""
    from quadcosim.models.parameters import DisturbanceStep

    scenario = tmp_path / "fault.toml"
    scenario.write_text(f"""extends = "{SCENARIOS / 'limits' / 'rotor-helix.toml'}"
stop_time = 2.0
[[events]]
time = 0.5
variable = "plant.dist_tau_psi"
action = "set"
value = 0.05
[[events]]
time = 1.0
variable = "plant.rotor_efficiency_1"
action = "set"
value = 0.5
""")
    outcome = simulate_file(scenario)
    events = (DisturbanceStep(0.5, "dist_tau_psi", 0.05),
              DisturbanceStep(1.0, "rotor_efficiency_1", 0.5))
    ref = simulate(ClosedLoopConfig(
        esspc=enhanced_esspc_parameters(), rotor_limits=RotorLimits(), stop_time=2.0,
        hinf=HinfParameters(torque_limits=True, anti_windup=True), disturbances=events))
    for column in ["plant." + s for s in STATE]:
        assert np.array_equal(outcome.columns[column], ref[column]), column
    assert outcome.columns["plant.rotor_efficiency_1"][-1] == 0.5


def test_a_waypoint_scenario_runs_from_any_working_directory(tmp_path, monkeypatch):
    """The slalom's waypoints_file is relative to its scenario file: the orchestrator hands
    the FMU an absolute path, and the metrics read the same file."""
    monkeypatch.chdir(tmp_path)
    outcome = simulate_file(SCENARIOS / "tracking" / "slalom-enhanced.toml",
                            ["stop_time=1.0", "metrics={window=[0.0, 1.0]}"])
    csv = (SCENARIOS / "tracking" / "slalom.csv").resolve()
    assert outcome.summary["instances"]["mpc"]["parameters"]["waypoints_file"] == str(csv)
    assert outcome.summary["metrics"]["position"]["rmse_3d_m"] < 1.0
