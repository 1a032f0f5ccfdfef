"""The master hosts FMI 3.0 co-simulation FMUs exactly as it hosts FMI 2.0 ones.

The project's native FMUs exist in both versions from one C source (``native_fmus``), and the
pythonfmu FMUs (``project_fmus``) are FMI 2.0: the paper's loop through the native FMI 3.0
FMUs, the native FMI 2.0 FMUs, the pythonfmu FMUs and a mix of versions gives the same bits
under Gauss–Seidel and Jacobi, through the compiled stepper and the Python loop, with the
scenario's disturbance steps, parameters of every type, tunable-parameter changes and sensor
faults mid-run. An FMI 3.0 failure is the same one line as an FMI 2.0 one, with the FMI 3.0
function and status; a broken FMI 3.0 archive is bad input; instances are freed and made
again run after run.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from quadcosim.errors import SimulationError, UserError
from quadcosim.orchestrator import run as master_run
from quadcosim.orchestrator.execution import Execution
from quadcosim.orchestrator.fmu import read_fmu
from quadcosim.orchestrator.slave import Fmi2Slave, Fmi3Slave, Slave
from quadcosim.paper.project import ProjectResolver, load
from quadcosim.paper.run import run

from ..conftest import SCENARIOS, assert_same_run, copy_archive

PAPER = SCENARIOS / "paper.toml"
#: The paper's FMUs (instances plant, mpc, hinf).
PAPER_FMUS = ("QuadrotorPlant", "ESSPCController", "HinfAttitudeController")
#: 12 s of the paper: its first disturbance step (yaw moment, 5 s) and 60 E-SSPC samples.
SHORT = ("stop_time=12.0",)


def native(native_fmus, versions: str | dict[str, str]):
    """An FMU resolver: the project's FMU names → native FMUs of the FMI version ``versions``
    (one for all, or by FMU name; a name left out: the pythonfmu FMU), anything else a path."""
    project = ProjectResolver()

    def resolve(spec: str, base_dir: Path, where: str) -> Path:
        version = versions if isinstance(versions, str) else versions.get(spec)
        if version is None or (spec, version) not in native_fmus:
            return project(spec, base_dir, where)
        return Path(native_fmus[(spec, version)])

    return resolve


def simulate(resolver=None, overrides=SHORT, algorithm=None, scenario=PAPER):
    """The paper's run (with its metrics) in memory, the table collected; ``resolver`` None:
    the pythonfmu FMUs."""
    return run(load(scenario, list(overrides), algorithm, resolver), write=False, collect=True)


@pytest.fixture(params=["compiled", "python"])
def stepper(request, monkeypatch):
    """Both stepping paths: the compiled stepper (every instance an FMU), or the Python loop
    (without ``Slave.fmi_functions`` the algorithm cannot hand the FMI calls to C)."""
    if request.param == "python":
        monkeypatch.delattr(Slave, "fmi_functions")
    return request.param


def test_an_fmi3_description_is_the_fmi2_one_with_fmi3_types(native_fmus):
    """read_fmu maps FMI 3.0's Float64/Int32/Boolean/String onto Real/Integer/Boolean/String,
    keeps the FMI 3.0 type, reads the sampled-data annotation from ``<Annotations>`` and the
    DefaultExperiment's step; otherwise both versions describe the same FMU (FMI 3.0 adds
    the independent variable ``time``)."""
    for name in (*PAPER_FMUS, "WindDisturbance"):
        two = read_fmu(native_fmus[(name, "2.0")], name)
        three = read_fmu(native_fmus[(name, "3.0")], name)
        assert (two.fmi_version, three.fmi_version) == ("2.0", "3.0")
        assert three.guid.startswith("{") and three.guid != two.guid
        assert three.model_identifier == two.model_identifier == name
        assert three.default_step == two.default_step is not None
        assert three.sample_period_parameter == two.sample_period_parameter
        assert three.units == two.units
        time = three.variables["time"]
        assert (time.type, time.causality, time.fmi_type) == ("Real", "independent", "Float64")
        assert list(three.variables) == [*two.variables, "time"]
        for var in two.variables.values():
            other = three.variables[var.name]
            assert (other.value_reference, other.type, other.causality, other.variability,
                    other.start, other.unit) == (var.value_reference, var.type, var.causality,
                                                 var.variability, var.start, var.unit), var.name
            assert var.fmi_type is None
            assert other.fmi_type == {"Real": "Float64", "Integer": "Int32"}.get(var.type,
                                                                                var.type)
    mpc = read_fmu(native_fmus[("ESSPCController", "3.0")], "mpc")
    assert mpc.sample_period_parameter == "sample_time"
    assert {v.name: v.type for v in mpc.variables.values() if v.type != "Real"} == {
        "N2_z": "Integer", "Nu_z": "Integer", "N2_xy": "Integer", "Nu_xy": "Integer",
        "constrained": "Boolean", "disturbance_observer": "Boolean", "trajectory": "String",
        "waypoints_file": "String"}
    assert mpc.variables["N2_z"].integer_range == (-2**31, 2**31)
    assert read_fmu(native_fmus[("QuadrotorPlant", "3.0")], "p").sample_period_parameter is None
    with pytest.raises(UserError, match=r"--set 'mpc.N2_z=2147483648': .*N2_z is Integer, "
                                        r"expected a 32-bit integer, got 2147483648"):
        load(PAPER, ["mpc.N2_z=2147483648"], None, native(native_fmus, "3.0"))


def test_slave_is_made_in_the_fmus_version(native_fmus, project_fmus):
    """``Slave(instance)`` is an Fmi3Slave for an FMI 3.0 FMU, an Fmi2Slave for an FMI 2.0
    one; the compiled stepper takes both."""
    scenario = load(PAPER, ["stop_time=0.2"], None,
                    native(native_fmus, {"QuadrotorPlant": "3.0", "HinfAttitudeController": "3.0"}))
    slaves = {name: Slave(inst) for name, inst in scenario.instances.items()}
    try:
        assert type(slaves["plant"]) is Fmi3Slave and type(slaves["hinf"]) is Fmi3Slave
        assert type(slaves["mpc"]) is Fmi2Slave  # the pythonfmu ESSPCController
        assert slaves["plant"].fmi_functions()[0] == 3 and slaves["mpc"].fmi_functions()[0] == 2
        execution = Execution(scenario, slaves)
        execution.algorithm.initialize()
        assert execution.algorithm._stepper is not None  # the compiled path
        execution.start()
        execution.run()
        assert execution.algorithm.statistics()["plant"][1] == 200
    finally:
        for slave in slaves.values():
            slave.free()


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_paper_through_fmi3_fmi2_and_pythonfmu_is_one_run(algorithm, stepper, native_fmus,
                                                               project_fmus):
    """The paper's 12 s (its yaw disturbance step at 5 s) with the native FMI 3.0 FMUs equals
    the native FMI 2.0 FMUs' run and the pythonfmu FMUs' run bit for bit: the table, the
    event applied, the metrics, the steps of each instance."""
    three = simulate(native(native_fmus, "3.0"), algorithm=algorithm)
    two = simulate(native(native_fmus, "2.0"), algorithm=algorithm)
    python = simulate(algorithm=algorithm)
    for other in (two, python):
        assert_same_run(three, other)
        for key in ("steps", "applied_events"):
            assert three.summary["run"][key] == other.summary["run"][key]
        assert three.summary["metrics"] == other.summary["metrics"]
    assert [e["time_s"] for e in three.summary["run"]["applied_events"]] == [5.0]
    assert three.summary["algorithm"] == algorithm


def test_a_scenario_mixing_fmi2_and_fmi3_instances_is_the_same_run(native_fmus, project_fmus):
    """Instances of FMI 2.0 and FMI 3.0 FMUs in one scenario, either way round, and native
    with pythonfmu FMUs, give the all-pythonfmu run's bits."""
    reference = simulate()
    mixes = [{"QuadrotorPlant": "3.0", "ESSPCController": "2.0", "HinfAttitudeController": "3.0"},
             {"QuadrotorPlant": "2.0", "ESSPCController": "3.0", "HinfAttitudeController": "2.0"},
             {"ESSPCController": "3.0"}]  # plant and hinf: the pythonfmu FMUs
    for mix in mixes:
        result = simulate(native(native_fmus, mix))
        assert_same_run(reference, result)
        assert result.summary["metrics"] == reference.summary["metrics"]


def test_parameters_of_every_type_and_changes_mid_run_act_alike(stepper, native_fmus,
                                                                project_fmus):
    """Parameters set before initialisation through every typed setter (Int32 ``N2_z``,
    Boolean ``rotor_mode``, String ``trajectory``, Float64 ``w1``), a tunable parameter
    changed mid-run (a rotor losing thrust), a ramp on an unconnected input, a sensor fault
    on a connection (which moves the run from the compiled stepper to the Python loop) and
    its reset: the FMI 3.0 run is the FMI 2.0 run and the pythonfmu run."""
    events = ('events=['
              '{time = 0.5, variable = "plant.rotor_efficiency_2", action = "set", value = 0.6},'
              '{time = 0.8, variable = "plant.dist_tau_phi", action = "ramp", value = 0.2, '
              'duration = 0.5},'
              '{time = 1.0, variable = "plant.z", action = "bias", value = 0.02},'
              '{time = 1.6, variable = "plant.z", action = "reset"}]')
    overrides = ["stop_time=2.0", "plant.rotor_mode=true", "mpc.N2_z=4",
                 'mpc.trajectory="circle"', "hinf.w1=0.06", events]
    three = simulate(native(native_fmus, "3.0"), overrides)
    assert_same_run(three, simulate(native(native_fmus, "2.0"), overrides))
    assert_same_run(three, simulate(None, overrides))
    assert len(three.summary["run"]["applied_events"]) == 4
    assert three["plant.rotor_efficiency_2"][499] == 1.0
    assert three["plant.rotor_efficiency_2"][500] == 0.6
    plain = simulate(native(native_fmus, "3.0"), ["stop_time=2.0", "plant.rotor_mode=true"])
    for name in ("mpc.U1", "plant.x", "hinf.tau_phi"):  # the parameters acted
        assert not np.array_equal(plain[name], three[name]), name


def _one_failure(native_fmus, version, overrides, error=SimulationError):
    """The error of a 1 s paper run through the master alone (no metrics observers)."""
    scenario = load(PAPER, ["stop_time=1.0", *overrides], None, native(native_fmus, version))
    with pytest.raises(error) as info:
        master_run(scenario, write=False, collect=True)
    return info.value


@pytest.mark.parametrize("case, overrides, function, log", [
    ("the plant diverges", ['events=[{time = 0.5, variable = "plant.dist_tau_phi", '
                            'action = "set", value = 1e300}]'],
     "DoStep(h = 0.001 s)", "the plant state became non-finite at t = 0.501 s"),
    ("a tunable parameter refused", ["plant.rotor_mode=true",
                                     'events=[{time = 0.5, variable = "plant.rotor_efficiency_1",'
                                     ' action = "set", value = 1.5}]'],
     "Set{real}", "parameter 'rotor_efficiency' must be 4 values in [0, 1], got (1.5, 1.0, "
                  "1.0, 1.0)"),
])
def test_an_fmi3_failure_mid_run_is_one_line_naming_instance_function_status(
        case, overrides, function, log, stepper, native_fmus):
    """fmi3Error from fmi3DoStep or fmi3SetFloat64 mid-run: a SimulationError of one line
    that names the file, the instance, the FMI 3.0 function, the time, ``fmi3Error`` and the
    FMU's message, with the partial result; the FMI 2.0 FMU's line is the same but for the
    version — on both stepping paths."""
    errors = {version: _one_failure(native_fmus, version, overrides)
              for version in ("2.0", "3.0")}
    names = {"2.0": {"real": "Real"}, "3.0": {"real": "Float64"}}
    for version, error in errors.items():
        fmi = f"fmi{version[0]}"
        expected = f"{fmi}{function.format(**names[version])}"
        text = str(error)
        assert "\n" not in text
        assert text.startswith(f"{native_fmus[('QuadrotorPlant', version)]}: instance 'plant': "
                               f"{expected} at t = 0.5 s returned {fmi}Error. FMU log: "), text
        assert text.endswith(log), text
        assert (error.instance, error.function, error.status, error.time) == \
            ("plant", expected, f"{fmi}Error", 0.5)
        assert error.log[-1] == log
        assert not error.result.complete
        assert error.result.time[-1] == pytest.approx(0.499)
    assert str(errors["3.0"]).replace("fmi3", "fmi2").replace("Float64", "Real") == \
        str(errors["2.0"])


def test_an_fmi3_fmu_that_refuses_its_parameters_is_bad_input(native_fmus):
    """A parameter the FMI 3.0 FMU refuses at fmi3ExitInitializationMode (``Ixx`` < 0, an
    unknown trajectory): a UserError naming the function, fmi3Error and the FMU's reason."""
    for overrides, instance, reason in (
            (["plant.Ixx=-0.004"], "plant", "parameter 'Ixx' must be a finite number > 0, got "
                                            "-0.004"),
            (['mpc.trajectory="nope"'], "mpc", "parameter 'trajectory' must be one of helix, "
                                               "circle, hover, figure_eight, waypoints, got "
                                               "'nope'")):
        error = _one_failure(native_fmus, "3.0", overrides, UserError)
        assert f"instance '{instance}': fmi3ExitInitializationMode returned fmi3Error. " \
               f"FMU log: {reason}" in str(error)
        assert "\n" not in str(error)


def test_quadcosim_run_reports_an_fmi3_failure_in_one_line(native_fmus, tmp_path, capsys):
    """Through the command line: exit 3, one line on stderr naming fmi3DoStep and fmi3Error,
    the partial table and summary written."""
    from quadcosim.cli import main

    text = PAPER.read_text(encoding="utf-8")
    for name in PAPER_FMUS:
        path = Path(native_fmus[(name, "3.0")]).as_posix()
        text = text.replace(f'fmu = "{name}"', f'fmu = "{path}"')
    scenario = tmp_path / "paper3.toml"
    scenario.write_text(text + '\n[[events]]\ntime = 0.2\nvariable = "plant.dist_tau_theta"\n'
                               'action = "set"\nvalue = 1e300\n', encoding="utf-8")
    out = tmp_path / "out"
    code = main(["run", str(scenario), "--out", str(out), "--no-progress", "--no-plots",
                 "--set", "stop_time=1.0"])
    err = capsys.readouterr().err
    assert code == 3, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert re.search(r"fmi3/QuadrotorPlant.fmu: instance 'plant': fmi3DoStep\(h = 0.001 s\) "
                     r"at t = 0.2 s returned fmi3Error\. FMU log: .*the plant state became "
                     r"non-finite at t = 0.201 s; partial results in ", err), err
    assert (out / "summary.partial.json").is_file() and (out / "results.csv.partial").is_file()


def _broken(native_fmus, tmp_path, name, **changes) -> Path:
    return copy_archive(native_fmus[("QuadrotorPlant", "3.0")], tmp_path / f"{name}.fmu",
                        **changes)


def _description(edit):
    return lambda member, data: edit(data) if member == "modelDescription.xml" else data


@pytest.mark.parametrize("case, changes, expected", [
    ("no binary", {"drop": ("binaries/",)},
     r"instance 'plant': cannot load or instantiate the FMU: Cannot find shared library "
     r".*QuadrotorPlant\.so"),
    ("another token", {"edit": _description(lambda d: re.sub(
        rb'instantiationToken="[^"]*"', b'instantiationToken="{not-this-one}"', d))},
     r"instance 'plant': cannot load or instantiate the FMU: Failed to instantiate FMU "
     r"FMU log: fmi3Instantiate.*\{not-this-one\}"),
    ("truncated description", {"edit": _description(lambda d: d[:len(d) // 2])},
     r"instances.plant.fmu: not a valid FMU \("),
    ("unsupported version", {"edit": _description(lambda d: d.replace(
        b'fmiVersion="3.0"', b'fmiVersion="4.0"'))},
     r"instances.plant.fmu: not a valid FMU \(Unsupported FMI version: 4\.0\)"),
    ("no co-simulation", {"edit": _description(lambda d: d.replace(
        b"<CoSimulation ", b"<ModelExchange "))},
     r"instances.plant.fmu: the FMU does not support co-simulation"),
])
def test_a_broken_fmi3_archive_is_bad_input(case, changes, expected, native_fmus, tmp_path):
    """A broken FMI 3.0 FMU is a UserError of one line, when it is read or instantiated."""
    broken = _broken(native_fmus, tmp_path, case.replace(" ", "_"), **changes)

    def resolver(spec, base_dir, where):
        return broken if spec == "QuadrotorPlant" else native(native_fmus, "3.0")(
            spec, base_dir, where)

    with pytest.raises(UserError) as info:
        simulate(resolver, ["stop_time=0.2"])
    message = str(info.value)
    assert "\n" not in message
    assert re.search(expected, message), message


def test_fmi3_instances_are_freed_and_made_again_run_after_run(native_fmus):
    """50 runs in one process through the FMI 3.0 FMUs (a campaign worker): each complete
    and the same, each FMU's library loaded once."""
    def loaded() -> set[str]:
        maps = Path("/proc/self/maps").read_text().splitlines()
        return {line.split()[-1] for line in maps if "/binaries/x86_64-linux/" in line}

    scenario = load(PAPER, ["stop_time=0.2"], None, native(native_fmus, "3.0"))
    first = run(scenario, write=False, collect=True)
    libraries = loaded()
    assert len([p for p in libraries if p.endswith(("QuadrotorPlant.so", "ESSPCController.so",
                                                    "HinfAttitudeController.so"))]) >= 3
    for _ in range(49):
        again = run(scenario, write=False, collect=True)
        assert again.complete
        assert_same_run(first, again)
    assert loaded() == libraries


#: A tiny FMI 3.0 FMU in C for what the project's FMUs never do: after ``stop_at`` (s) its
#: fmi3DoStep asks to terminate (mode 0), returns early (1), returns fmi3Discard (2) or
#: fmi3Fatal (3), or sets eventHandlingNeeded and goes on (4). Output ``y`` is its time.
STOPPING_C = r"""
#include <stdbool.h>
#include <stddef.h>
#include <stdlib.h>
typedef void (*Logger)(void *, int, const char *, const char *);
typedef struct { double time, stop_at; int mode; Logger log; void *env; } Inst;
const char *fmi3GetVersion(void) { return "3.0"; }
void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resources,
        bool visible, bool loggingOn, bool eventModeUsed, bool earlyReturnAllowed,
        const unsigned *required, size_t nRequired, void *env, Logger log, void *update) {
    Inst *inst = calloc(1, sizeof *inst);
    inst->stop_at = 0.5; inst->log = log; inst->env = env;
    return inst;
}
void fmi3FreeInstance(void *p) { free(p); }
int fmi3EnterInitializationMode(void *p, bool toleranceDefined, double tolerance,
        double start, bool stopDefined, double stop) { ((Inst *)p)->time = start; return 0; }
int fmi3ExitInitializationMode(void *p) { return 0; }
int fmi3Terminate(void *p) { return 0; }
int fmi3SetFloat64(void *p, const unsigned *vr, size_t n, const double *v, size_t nv) {
    for (size_t k = 0; k < n; k++) if (vr[k] == 2) ((Inst *)p)->stop_at = v[k];
    return 0;
}
int fmi3SetInt32(void *p, const unsigned *vr, size_t n, const int *v, size_t nv) {
    for (size_t k = 0; k < n; k++) if (vr[k] == 3) ((Inst *)p)->mode = v[k];
    return 0;
}
int fmi3GetFloat64(void *p, const unsigned *vr, size_t n, double *v, size_t nv) {
    Inst *inst = p;
    for (size_t k = 0; k < n; k++) v[k] = vr[k] == 2 ? inst->stop_at : inst->time;
    return 0;
}
int fmi3DoStep(void *p, double t, double h, bool noSetState, bool *event, bool *terminate,
        bool *early, double *last) {
    Inst *inst = p;
    *event = *terminate = *early = false;
    inst->time = t + h;
    if (t + h > inst->stop_at + 1e-12) {
        inst->log(inst->env, 0, "logEvents", "past stop_at");
        switch (inst->mode) {
        case 0: *terminate = true; break;
        case 1: *early = true; inst->time = inst->stop_at; break;
        case 2: return 2;
        case 3: return 4;
        default: *event = true;
        }
    }
    *last = inst->time;
    return 0;
}
"""
STOPPING_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="QcStopping" instantiationToken="{qc-stop}">
  <CoSimulation modelIdentifier="QcStopping" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous"/>
    <Float64 name="stop_at" valueReference="2" causality="parameter" variability="fixed"
             start="0.5"/>
    <Int32 name="mode" valueReference="3" causality="parameter" variability="fixed" start="0"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture(scope="module")
def stopping_fmu(tmp_path_factory) -> Path:
    """The tiny FMI 3.0 FMU above, compiled with the system's C compiler."""
    import inspect
    import subprocess
    import zipfile

    from fmpy.fmi3 import FMU3Slave

    folder = tmp_path_factory.mktemp("stopping")
    defined = set(re.findall(r"\b(fmi3\w+)\(", STOPPING_C))
    stubs = "".join(f"int {name}(void) {{ return 3; }}\n"  # FMPy loads every fmi3 function
                    for name, _ in inspect.getmembers(FMU3Slave)
                    if name.startswith("fmi3") and name not in defined)
    source = folder / "stopping.c"
    source.write_text(STOPPING_C + stubs)
    library = folder / "QcStopping.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O1", "-o", str(library), str(source)],
                   check=True, capture_output=True)
    fmu = folder / "QcStopping.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", STOPPING_XML)
        archive.write(library, "binaries/x86_64-linux/QcStopping.so")
    return fmu


def _stopping_run(fmu: Path, tmp_path: Path, mode: int):
    from quadcosim.orchestrator import load_scenario

    scenario = tmp_path / "stopping.toml"
    scenario.write_text(f'stop_time = 1.0\nstep = 0.1\n[instances.stop]\nfmu = "{fmu.as_posix()}"\n'
                        f"parameters = {{ mode = {mode} }}\n")
    return master_run(load_scenario(scenario), write=False, collect=True)


@pytest.mark.parametrize("mode, expected, status", [
    (0, "fmi3DoStep(h = 0.1 s) at t = 0.5 s asked to terminate the simulation "
        "(terminateSimulation = true). FMU log: past stop_at", None),
    (1, "fmi3DoStep(h = 0.1 s) at t = 0.5 s returned early (earlyReturn = true), which the "
        "master does not allow (earlyReturnAllowed = false). FMU log: past stop_at", None),
    (2, "fmi3DoStep(h = 0.1 s) at t = 0.5 s returned fmi3Discard. FMU log: past stop_at",
     "fmi3Discard"),
    (3, "fmi3DoStep(h = 0.1 s) at t = 0.5 s returned fmi3Fatal. FMU log: past stop_at",
     "fmi3Fatal"),
])
def test_an_fmi3_step_that_stops_the_run(mode, expected, status, stepper, stopping_fmu,
                                         tmp_path, monkeypatch):
    """An FMI 3.0 step that asks to terminate, returns early, discards or is fatal ends the
    run with one line naming fmi3DoStep, on both stepping paths, the partial table kept; a
    fatal instance is not freed and marks the process (``FATAL_IN_PROCESS``)."""
    from quadcosim.orchestrator import slave

    monkeypatch.setattr(slave, "FATAL_IN_PROCESS", False)  # restored: the session goes on
    with pytest.raises(SimulationError) as info:
        _stopping_run(stopping_fmu, tmp_path, mode)
    error = info.value
    assert str(error) == f"{stopping_fmu}: instance 'stop': {expected}"
    assert (error.instance, error.function, error.status, error.time) == \
        ("stop", "fmi3DoStep(h = 0.1 s)", status, 0.5)
    assert error.result.time.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert slave.FATAL_IN_PROCESS is (mode == 3)


def test_an_fmi3_step_needing_event_handling_goes_on(stepper, stopping_fmu, tmp_path):
    """Without event mode ``eventHandlingNeeded`` means nothing to the master: the run
    completes."""
    result = _stopping_run(stopping_fmu, tmp_path, 4)
    assert result.complete
    np.testing.assert_allclose(result["stop.y"], np.arange(11) / 10, rtol=0, atol=1e-12)
