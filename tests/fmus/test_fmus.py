"""The three FMUs: standard, equal to the models, sampled-data, isolated, with full state."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from quadcosim.fmus.build import FMUS
from quadcosim.fmus.validate_cli import model_checks
from quadcosim.models.closed_loop import simulate
from quadcosim.models.esspc import ESSPCController as ESSPCModel
from quadcosim.models.hinf import HinfAttitudeController as HinfModel
from quadcosim.models.parameters import (
    STATE_NAMES,
    ESSPCParameters,
    HinfParameters,
    InitialState,
    QuadrotorParameters,
)
from quadcosim.models.plant import QuadrotorPlant as PlantModel
from quadcosim.models.trajectories import Helix

STATE = list(STATE_NAMES)  # the plant's outputs, in their order
FMU_NAMES = sorted(FMUS)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmpy_validate_and_our_checks_find_no_problem(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    assert model_checks(fmus[name]) == []


def test_model_description_is_complete(fmus):
    from fmpy import read_model_description

    md = read_model_description(str(fmus["QuadrotorPlant"]))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["x"].unit == "m" and by_name["tau_phi"].unit == "N.m"
    assert by_name["Ixx"].unit == "kg.m2" and by_name["Ixx"].variability == "fixed"
    assert by_name["rotor_efficiency_1"].variability == "tunable"
    assert by_name["hover_thrust"].causality == "calculatedParameter"
    assert {u.name for u in md.unitDefinitions} >= {"m", "m/s", "rad", "rad/s", "N", "N.m", "kg",
                                                   "kg.m2", "s"}
    assert md.defaultExperiment.stepSize == "0.001"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert all(u.dependencies == [] for u in md.outputs)
    mpc = read_model_description(str(fmus["ESSPCController"]))
    assert {v.variability for v in mpc.modelVariables if v.causality == "output"} == {"discrete"}


def test_default_experiment_is_the_base_step_and_controllers_declare_their_sample_period(fmus):
    """A standard single-rate master steps everything at the DefaultExperiment step: the base
    step for all three FMUs; the controllers name their sample-period parameter in the
    vendor annotation, in schema order, and fmpy validate still finds no problem."""
    import zipfile

    from fmpy import read_model_description

    from quadcosim.annotations import sample_period_parameter

    for name, period in (("QuadrotorPlant", None), ("ESSPCController", "sample_time"),
                         ("HinfAttitudeController", "sample_time")):
        assert read_model_description(str(fmus[name])).defaultExperiment.stepSize == "0.001"
        xml = zipfile.ZipFile(fmus[name]).read("modelDescription.xml")
        assert sample_period_parameter(xml) == period
        text = xml.decode()
        if period:
            assert ('<VendorAnnotations>\n\t\t<Tool name="quadcosim">\n\t\t\t'
                    '<SampledData periodParameter="sample_time"/>') in text
            assert text.index("<DefaultExperiment") < text.index("<VendorAnnotations>") \
                < text.index("<ModelVariables>")
        else:
            assert "VendorAnnotations" not in text
        assert validate_fmu(str(fmus[name])) == []


def helix_inputs(times):
    """A smooth 12-state input table (a vehicle flying near the helix)."""
    h = Helix()
    rows = []
    for t in times:
        p = h.evaluate(t)
        rows.append((t, *(np.array(p.position) + 0.05 * np.sin(t)), *p.velocity,
                     0.02 * np.sin(3 * t), -0.01 * np.cos(2 * t), 0.9 + 0.1 * np.sin(t),
                     0.06 * np.cos(3 * t), 0.02 * np.sin(2 * t), 0.1 * np.cos(t)))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in STATE])


def test_plant_fmu_alone_equals_the_model(fmus):
    h, n = 1e-3, 2000
    times = np.arange(n + 1) * h
    names = ["U1", "tau_phi", "tau_theta", "tau_psi", "dist_fx", "dist_tau_psi"]
    table = np.zeros(n + 1, dtype=[("time", float)] + [(s, float) for s in names])
    table["time"] = times
    table["U1"] = 7.3 + 0.5 * np.sin(5 * times)
    table["tau_phi"] = 1e-3 * np.cos(7 * times)
    table["tau_theta"] = -5e-4 * np.sin(3 * times)
    table["tau_psi"] = 2e-4
    table["dist_fx"] = 0.1 * times
    table["dist_tau_psi"] = 1e-4 * np.cos(times)
    result = simulate_fmu(str(fmus["QuadrotorPlant"]), stop_time=n * h, step_size=h,
                          output_interval=h, input=table, output=STATE)
    plant = PlantModel(QuadrotorParameters(), InitialState())
    expected = [plant.state]
    for k in range(n):
        r = table[k]
        expected.append(plant.step(h, r["U1"], (r["tau_phi"], r["tau_theta"], r["tau_psi"]),
                                   (r["dist_fx"], 0.0, 0.0), (0.0, 0.0, r["dist_tau_psi"])))
    got = np.stack([result[s] for s in STATE], axis=1)
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-12)


def test_esspc_fmu_alone_equals_the_model(fmus):
    T = ESSPCParameters().sample_time
    n = 50
    table = helix_inputs(np.arange(n + 1) * T)
    outputs = ["U1", "phi_ref", "theta_ref", "psi_ref", "x_ref"]
    result = simulate_fmu(str(fmus["ESSPCController"]), stop_time=n * T, step_size=T,
                          output_interval=T, input=table, output=outputs)
    model = ESSPCModel(ESSPCParameters(), Helix())
    for k in range(n):
        out = model.compute(k * T, [table[k][s] for s in STATE])
        # FMPy records after doStep(t_k, T), at t_{k+1}
        got = [result[k + 1][o] for o in outputs]
        np.testing.assert_allclose(got, [out.U1, out.phi_ref, out.theta_ref, out.psi_ref,
                                         out.x_ref], rtol=0, atol=1e-12)


def test_hinf_fmu_alone_equals_the_model(fmus):
    h, n = 1e-3, 3000
    times = np.arange(n + 1) * h
    names = ["phi_ref", "theta_ref", "psi_ref", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
    table = np.zeros(n + 1, dtype=[("time", float)] + [(s, float) for s in names])
    table["time"] = times
    table["phi_ref"], table["psi_ref"] = 0.05, 1.0
    table["phi"] = 0.01 * np.sin(4 * times)
    table["psi"] = 0.5 + 0.2 * times
    table["dphi"] = 0.04 * np.cos(4 * times)
    table["dpsi"] = 0.2
    outputs = ["tau_phi", "tau_theta", "tau_psi", "phi_d"]
    result = simulate_fmu(str(fmus["HinfAttitudeController"]), stop_time=n * h, step_size=h,
                          output_interval=h, input=table, output=outputs)
    model = HinfModel(HinfParameters(), h)
    for k in range(n):
        r = table[k]
        tau = model.compute((r["phi_ref"], r["theta_ref"], r["psi_ref"]),
                            (r["phi"], r["theta"], r["psi"]), (r["dphi"], r["dtheta"], r["dpsi"]))
        got = [result[k + 1][o] for o in outputs]
        np.testing.assert_allclose(got, [*tau, model.last_reference[0][0]], rtol=0, atol=1e-12)


def run_mpc(Instance, path, comm_step, n_samples):
    """Step the E-SSPC FMU at ``comm_step`` and return its outputs at each sample instant.

    The inputs at the sample instants are the same whatever the step; between instants they
    are perturbed, which a sampled-data controller must ignore.
    """
    T = ESSPCParameters().sample_time
    per = round(T / comm_step)
    inst = Instance(path, "mpc").init()
    rows = helix_inputs(np.arange(n_samples) * T)
    held = []
    for k in range(n_samples * per):
        j, between = divmod(k, per)
        values = [rows[j][s] + 0.1 * between for s in STATE]
        inst.fmu.setReal([inst.vr[s] for s in STATE], values)
        inst.fmu.doStep(k * comm_step, comm_step)
        if between == 0:
            held.append(inst.get("U1", "phi_ref", "theta_ref", "psi_ref"))
        else:
            assert inst.get("U1", "phi_ref", "theta_ref", "psi_ref") == held[-1]
    inst.free()
    return held


def test_mpc_stepped_at_1ms_and_at_T_gives_the_same_held_outputs(Instance, fmus):
    at_T = run_mpc(Instance, fmus["ESSPCController"], ESSPCParameters().sample_time, 10)
    at_1ms = run_mpc(Instance, fmus["ESSPCController"], 1e-3, 10)
    assert at_T == at_1ms


def test_a_step_that_does_not_divide_the_sample_time_is_an_error(Instance, fmus):
    inst = Instance(fmus["ESSPCController"]).init()
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.doStep(0.0, 0.03)
    assert any("does not divide sample_time" in m for m in inst.errors())
    inst.free()


def run_to(inst, t_start, t_stop, h=1e-3):
    out = None
    for k in range(round((t_stop - t_start) / h)):
        inst.fmu.setReal([inst.vr["U1"], inst.vr["tau_phi"]], [7.5, 1e-3 * math.sin(k * h)])
        inst.fmu.doStep(t_start + k * h, h)
        out = inst.get(*STATE)
    return out


STATEFUL_PARAMETERS = {  # parameters that give each FMU its fullest internal state
    "ESSPCController": {"disturbance_observer": True},
    "WindDisturbance": {"mean_wind_x": 2.0, "sigma_u": 0.8, "sigma_v": 0.5, "sigma_w": 0.3},
}


@pytest.mark.parametrize("name", FMU_NAMES)
def test_get_set_and_serialised_state_round_trip_bit_for_bit(Instance, fmus, name):
    inst = Instance(fmus[name]).init(**STATEFUL_PARAMETERS.get(name, {}))
    h = 1e-3 if name != "ESSPCController" else ESSPCParameters().sample_time
    inputs = {"QuadrotorPlant": ["U1", "tau_phi"], "ESSPCController": ["x", "z", "phi"],
              "HinfAttitudeController": ["phi_ref", "phi", "dpsi"],
              "WindDisturbance": ["vx", "vy", "vz"]}[name]
    outputs = [v.name for v in inst.md.modelVariables if v.causality == "output"]

    def advance(k0, k1):
        for k in range(k0, k1):
            inst.fmu.setReal([inst.vr[i] for i in inputs],
                             [0.3 + 0.1 * math.sin(k * 0.37 + j) for j in range(len(inputs))])
            inst.fmu.doStep(k * h, h)
        return inst.get(*outputs)

    advance(0, 40)
    state = inst.fmu.getFMUstate()
    first = advance(40, 90)
    inst.fmu.setFMUstate(state)
    again = advance(40, 90)
    assert first == again
    serialised = inst.fmu.serializeFMUstate(state)
    inst.fmu.freeFMUstate(state)
    advance(90, 100)
    restored = inst.fmu.deSerializeFMUstate(serialised)
    inst.fmu.setFMUstate(restored)
    assert advance(40, 90) == first
    inst.fmu.freeFMUstate(restored)
    # a fresh instance takes the serialised state too
    other = Instance(fmus[name], "other")
    other.fmu.setupExperiment(startTime=0.0)
    other.fmu.enterInitializationMode()
    other.set(**STATEFUL_PARAMETERS.get(name, {}))
    other.fmu.exitInitializationMode()
    s = other.fmu.deSerializeFMUstate(serialised)
    other.fmu.setFMUstate(s)
    inst.fmu, saved = other.fmu, inst.fmu
    assert advance(40, 90) == first
    inst.fmu = saved
    inst.free()
    other.free()


def test_two_plant_instances_with_different_parameters_are_isolated(Instance, fmus):
    light = Instance(fmus["QuadrotorPlant"], "light").init(m=0.5, Ixx=0.003)
    heavy = Instance(fmus["QuadrotorPlant"], "heavy").init(m=1.5, psi0=0.0)
    a = run_to(light, 0.0, 0.5)
    b = run_to(heavy, 0.0, 0.5)
    for params, init, got in ((QuadrotorParameters(m=0.5, Ixx=0.003), InitialState(), a),
                              (QuadrotorParameters(m=1.5), InitialState(psi=0.0), b)):
        plant = PlantModel(params, init)
        for k in range(500):
            plant.step(1e-3, 7.5, (1e-3 * math.sin(k * 1e-3), 0.0, 0.0))
        np.testing.assert_allclose(got, plant.state, rtol=0, atol=1e-12)
    assert a[2] > 0.5 > b[2]  # the light one climbs, the heavy one falls
    light.free()
    heavy.free()


def test_many_instances_in_one_process(Instance, fmus):
    """Regression test for pythonfmu 0.7's loader releasing the script namespace (build.py)."""
    for i in range(40):
        inst = Instance(fmus["HinfAttitudeController"], f"h{i}").init(wu=0.5 + i / 100)
        inst.fmu.doStep(0.0, 1e-3)
        assert inst.fmu.getReal([inst.vr["kd"]])[0] == pytest.approx(HinfParameters().kd)
        inst.free()


@pytest.mark.parametrize("name,param,value,expected", [
    ("QuadrotorPlant", "m", -1.0, "parameter 'm' must be a finite number > 0"),
    ("QuadrotorPlant", "Izz", 0.0, "parameter 'Izz'"),
    ("QuadrotorPlant", "internal_step", 0.0, "parameter 'internal_step'"),
    ("QuadrotorPlant", "internal_step", 1e-9, "parameter 'internal_step' must be a finite "
                                              "number >= 1e-06 s"),
    ("ESSPCController", "N2_z", 0, "parameter 'N2_z' must be an integer in [1, 200]"),
    ("ESSPCController", "N2_xy", 5000, "parameter 'N2_xy' must be an integer in [1, 200]"),
    ("ESSPCController", "sample_time", -0.1, "parameter 'sample_time'"),
    ("ESSPCController", "trajectory", "spiral", "parameter 'trajectory' must be one of"),
    ("ESSPCController", "trajectory", "waypoints", "parameter 'waypoints_file' must name"),
    ("HinfAttitudeController", "Ixx", 0.0, "parameter 'Ixx'"),
    ("HinfAttitudeController", "sample_time", 0.0, "parameter 'sample_time'"),
    ("HinfAttitudeController", "anti_windup", True, "parameter 'anti_windup' must be used with"),
    ("HinfAttitudeController", "tau_max_psi", -0.1, "parameter 'tau_max_psi'"),
    ("ESSPCController", "feedforward_lead", -0.1, "parameter 'feedforward_lead'"),
    ("ESSPCController", "observer_time_constant", 0.0, "parameter 'observer_time_constant'"),
    ("WindDisturbance", "sigma_u", -1.0, "parameter 'sigma_u'"),
    ("WindDisturbance", "seed", -1, "parameter 'seed' must be an integer >= 0"),
    ("WindDisturbance", "scale_length_w", 0.0, "parameter 'scale_length_w'"),
])
def test_bad_parameter_fails_initialisation_with_fmi2Error_naming_it(
        Instance, fmus, name, param, value, expected, capfd):
    inst = Instance(fmus[name])
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.set(**{param: value})
    with pytest.raises(FMICallException, match=r"fmi2ExitInitializationMode failed with status 3"):
        inst.fmu.exitInitializationMode()
    assert any(expected in m for m in inst.errors()), inst.messages
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.doStep(0.0, 1e-3)
    inst.fmu.terminate()
    inst.free()  # still freeable: nothing raised inside pythonfmu
    assert "Traceback" not in capfd.readouterr().err


def test_non_finite_input_is_fmi2Error(Instance, fmus):
    inst = Instance(fmus["QuadrotorPlant"]).init()
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.setReal([inst.vr["tau_phi"]], [float("nan")])
    assert inst.errors() == ["input 'tau_phi' must be finite, got nan"]
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.doStep(0.0, 1e-3)
    inst.free()


def test_fixed_parameter_cannot_change_after_initialisation(Instance, fmus):
    inst = Instance(fmus["QuadrotorPlant"]).init()
    with pytest.raises(FMICallException, match="status 3"):
        inst.set(m=2.0)
    assert "is fixed" in inst.errors()[0]
    inst.free()


def test_tunable_rotor_efficiency_loses_a_rotor(Instance, fmus):
    inst = Instance(fmus["QuadrotorPlant"]).init(rotor_mode=True)
    run_to(inst, 0.0, 0.1)
    inst.set(rotor_efficiency_2=0.0)
    inst.fmu.setReal([inst.vr["U1"]], [7.5])
    inst.fmu.doStep(0.1, 1e-3)
    thrusts = inst.get("rotor_thrust_1", "rotor_thrust_2", "rotor_thrust_3", "rotor_thrust_4")
    assert thrusts[1] == 0.0 and thrusts[0] > 1.0
    inst.free()


def test_fmu_runs_the_code_it_carries_not_the_hosts(Instance, fmus, monkeypatch):
    import quadcosim.models.plant as host_plant

    def broken(*args, **kwargs):
        raise RuntimeError("host copy called")

    monkeypatch.setattr(host_plant.QuadrotorPlant, "step", broken)
    inst = Instance(fmus["QuadrotorPlant"]).init()
    inst.fmu.setReal([inst.vr["U1"]], [0.74 * 9.81])
    inst.fmu.doStep(0.0, 1e-3)
    assert inst.errors() == []
    from quadcosim.fmus.build import bundle_package, content_hash

    package = bundle_package("QuadrotorPlant", content_hash())
    bundled = sys.modules[f"{package}.models.plant"]
    assert bundled.__file__.endswith(f"resources/{package}/models/plant.py")
    assert bundled.QuadrotorPlant is not host_plant.QuadrotorPlant
    inst.free()


def test_the_first_instantiation_imports_the_whole_bundle(Instance, fmus):
    """Nothing of an FMU's package is left to import from its folder after the first
    instantiation (a host may delete the folder): every module file the FMU carries is
    imported, from that FMU's own package."""
    import zipfile

    from quadcosim.fmus.build import bundle_package, content_hash

    package = bundle_package("HinfAttitudeController", content_hash())
    with zipfile.ZipFile(fmus["HinfAttitudeController"]) as zf:
        carried = {name[len("resources/"):-len(".py")].replace("/", ".").removesuffix(
            ".__init__") for name in zf.namelist()
            if name.startswith(f"resources/{package}/") and name.endswith(".py")}
    inst = Instance(fmus["HinfAttitudeController"]).init()
    assert len(carried) > 10 and carried <= set(sys.modules)
    assert f"{package}.models.closed_loop" in carried  # imported by no adapter
    inst.free()


def test_cosimulated_loop_of_the_three_fmus_equals_the_in_process_loop(Instance, fmus):
    """Gauss-Seidel mpc -> hinf -> plant at 1 ms, MPC at T: the FMUs add nothing (5 s)."""
    plant = Instance(fmus["QuadrotorPlant"], "plant").init()
    mpc = Instance(fmus["ESSPCController"], "mpc").init()
    hinf = Instance(fmus["HinfAttitudeController"], "hinf").init()
    T, h, n = ESSPCParameters().sample_time, 1e-3, 5000
    per = round(T / h)
    p_out = [plant.vr[s] for s in STATE]
    rows = []
    y = plant.fmu.getReal(p_out)
    for k in range(n):
        t = k * h
        if k == 2000:
            plant.set(dist_tau_psi=0.5)
        if k % per == 0:
            mpc.fmu.setReal([mpc.vr[s] for s in STATE], y)
            mpc.fmu.doStep(t, T)
            U1, *refs = mpc.get("U1", "phi_ref", "theta_ref", "psi_ref")
        hinf.fmu.setReal([hinf.vr[s] for s in ("phi_ref", "theta_ref", "psi_ref", "phi", "theta",
                                               "psi", "dphi", "dtheta", "dpsi")], refs + y[6:])
        hinf.fmu.doStep(t, h)
        tau = hinf.get("tau_phi", "tau_theta", "tau_psi")
        rows.append(y)
        plant.fmu.setReal([plant.vr[s] for s in ("U1", "tau_phi", "tau_theta", "tau_psi")],
                          [U1, *tau])
        plant.fmu.doStep(t, h)
        y = plant.fmu.getReal(p_out)
    rows.append(y)
    from quadcosim.models.closed_loop import ClosedLoopConfig
    from quadcosim.models.parameters import DisturbanceStep

    ref = simulate(ClosedLoopConfig(stop_time=n * h,
                                    disturbances=(DisturbanceStep(2.0, "dist_tau_psi", 0.5),)))
    expected = np.stack([ref[f"plant.{s}"] for s in STATE], axis=1)
    assert np.abs(np.array(rows) - expected).max() == 0.0
    for inst in (plant, mpc, hinf):
        inst.free()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_outputs_can_be_read_in_initialisation_mode(Instance, fmus, name):
    inst = Instance(fmus[name])
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    outputs = [v.name for v in inst.md.modelVariables
               if v.causality in ("output", "calculatedParameter")]
    if name == "QuadrotorPlant":
        inst.set(z0=2.0)
    before = inst.get(*outputs)
    inst.fmu.exitInitializationMode()
    assert before == inst.get(*outputs)  # the values initialisation settles on
    assert all(math.isfinite(v) for v in before)
    if name == "QuadrotorPlant":
        assert inst.get("z", "hover_thrust") == [2.0, pytest.approx(0.74 * 9.81)]
    assert inst.errors() == []
    inst.free()
