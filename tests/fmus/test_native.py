"""The native FMUs (fmus/native, issue 20): FMI 2.0 and FMI 3.0 FMUs of the plant, the E-SSPC,
the H∞ controller and the wind in C, which need nothing but the C runtime.

* FMPy's validation finds no problem, ``simulate_fmu`` runs each of them, and the layout is
  the standard's (binaries for Linux and Windows, ``sources/``, documentation), ≤ 1 MB;
* the binaries need libc and libm only (``readelf -d``, ``objdump -p``), and no libpython is
  mapped while they run (a C program that loads them reads its own /proc/self/maps);
* same bits: native FMI 2.0 = native FMI 3.0 = the pythonfmu FMUs = the Python models, over
  thousands of steps with varying inputs, in every mode (the constrained E-SSPC, whose QP is
  DAQP compiled from source here and the daqp wheel there, to rounding);
* the model descriptions state what the pythonfmu FMUs' do (one table, fmus/variables.py);
* the FMI state machine: misuse returns Error with a message, a refused call changes
  nothing, a failure of the model refuses later steps until a reset or a restored state,
  a bad or foreign FMU state is an Error (never a Fatal), and random call sequences never
  crash the process;
* from source: ``sources/`` alone, compiled in an empty folder (the documented ``cc`` line,
  and FMPy's CMake build), gives the same binary, and the same bits.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import tarfile
import textwrap
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from quadcosim.annotations import sample_period_parameter
from quadcosim.fmus import esspc_fmu, hinf_fmu, plant_fmu, wind_fmu
from quadcosim.fmus.native import build as native_build
from quadcosim.fmus.native.generate import model_description, short
from quadcosim.fmus.variables import INTERFACES

from .native_calls import ERROR, OK, Native, binary
from .test_documentation import _Page

NAMES = sorted(native_build.NATIVE_FMUS)
VERSIONS = ("2.0", "3.0")
CASES = [(name, version) for name in NAMES for version in VERSIONS]
IDS = [f"{name}-fmi{version[0]}" for name, version in CASES]
C_RUNTIME = {"libc.so.6", "libm.so.6"}
WINDOWS_OWN = {"kernel32.dll", "msvcrt.dll"}


@pytest.fixture(scope="session")
def extracted(native_fmus, tmp_path_factory) -> dict[tuple[str, str], Path]:
    """(FMU name, FMI version) → the FMU extracted into a folder of its own."""
    folders = {}
    for key, path in native_fmus.items():
        folder = tmp_path_factory.mktemp(f"{key[0]}-{short(key[1])}")
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
        folders[key] = folder
    return folders


def bits(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


# -------------------------------------------------------------------------- the archives

@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_fmpy_finds_no_problem(native_fmus, name, version):
    assert validate_fmu(str(native_fmus[name, version])) == []


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_the_archive_has_the_standard_layout_and_at_most_1_mb(native_fmus, name, version):
    path = native_fmus[name, version]
    assert path.stat().st_size <= 1_000_000
    with zipfile.ZipFile(path) as zf:
        members = set(zf.namelist())
        md = read_model_description(str(path))
        build_description = zf.read("sources/buildDescription.xml") if version == "3.0" \
            else None
    linux = native_build.PLATFORM_FOLDERS[version, "linux"]
    windows = native_build.PLATFORM_FOLDERS[version, "windows"]
    assert f"binaries/{linux}/{name}.so" in members
    assert f"binaries/{windows}/{name}.dll" in members, \
        "no Windows binary: install mingw-w64 (Debian's gcc-mingw-w64-x86-64, see README)"
    assert "documentation/index.html" in members
    compiled = native_build.compiled_files(name, version, native_build.daqp_sources())
    assert {f"sources/{f}" for f in compiled} <= members
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert list(listed) == list(compiled)
    if version == "2.0":
        assert b"<SourceFiles>" in zipfile.ZipFile(path).read("modelDescription.xml")
    else:
        assert b'language="C99"' in build_description
    assert md.coSimulation.modelIdentifier == name
    assert not md.coSimulation.needsExecutionTool


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_the_binaries_need_the_c_runtime_only(extracted, name, version):
    folder = extracted[name, version]
    so = binary(folder, version)
    dynamic = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True,
                             check=True).stdout
    needed = {line.split("[")[1].rstrip("]") for line in dynamic.splitlines()
              if "(NEEDED)" in line}
    assert needed <= C_RUNTIME and not any("python" in n for n in needed), needed
    exported = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True,
                              text=True, check=True).stdout.split()
    assert all(s.startswith(short(version)) for s in exported[2::3]), exported
    dll = folder / "binaries" / native_build.PLATFORM_FOLDERS[version, "windows"] / f"{name}.dll"
    dump = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True,
                          text=True, check=True).stdout
    dlls = {line.split(":", 1)[1].strip().lower() for line in dump.splitlines()
            if "DLL Name:" in line}
    assert dlls <= WINDOWS_OWN, dlls


PROBE = r"""
/* Loads a native FMU's binary, runs it, and says whether a libpython is mapped. */
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
typedef void *(*inst2)(const char *, int, const char *, const char *, const void *, int, int);
typedef void *(*inst3)(const char *, const char *, const char *, int, int, int, int,
                       const void *, size_t, void *, void *, void *);
typedef int (*call0)(void *);
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL), *c;
    int fmi3 = argv[2][0] == '3', status = 0;
    char line[4096];
    struct { void *logger, *allocate, *free, *step, *env; } callbacks = {0};
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    if (fmi3) {
        c = ((inst3)dlsym(lib, "fmi3InstantiateCoSimulation"))("probe", argv[3], "", 0, 0, 0, 0,
                                                                0, 0, 0, 0, 0);
        status |= ((int (*)(void *, int, double, double, int, double))dlsym(
            lib, "fmi3EnterInitializationMode"))(c, 0, 0.0, 0.0, 0, 0.0);
    } else {
        c = ((inst2)dlsym(lib, "fmi2Instantiate"))("probe", 1, argv[3], "", &callbacks, 0, 0);
        status |= ((int (*)(void *, int, double, double, int, double))dlsym(
            lib, "fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0);
        status |= ((call0)dlsym(lib, "fmi2EnterInitializationMode"))(c);
    }
    if (!c) return 3;
    status |= ((call0)dlsym(lib, fmi3 ? "fmi3ExitInitializationMode"
                                      : "fmi2ExitInitializationMode"))(c);
    for (int k = 0; k < 1000; k++) {
        if (fmi3) {
            int flags[3]; double last;
            status |= ((int (*)(void *, double, double, int, void *, void *, void *, double *))
                       dlsym(lib, "fmi3DoStep"))(c, k * 1e-3, 1e-3, 1, &flags[0], &flags[1],
                                                 &flags[2], &last);
        } else {
            status |= ((int (*)(void *, double, double, int))dlsym(lib, "fmi2DoStep"))(
                c, k * 1e-3, 1e-3, 1);
        }
    }
    FILE *maps = fopen("/proc/self/maps", "r");
    while (fgets(line, sizeof line, maps))
        if (strstr(line, "libpython")) { printf("mapped: %s", line); return 4; }
    printf("status %d\n", status);
    return status;
}
"""


@pytest.fixture(scope="session")
def probe(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("probe")
    (folder / "probe.c").write_text(PROBE)
    subprocess.run(["cc", "-O1", "-o", str(folder / "probe"), str(folder / "probe.c"), "-ldl"],
                   check=True)
    return folder / "probe"


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_no_python_is_mapped_while_they_run(extracted, probe, name, version):
    folder = extracted[name, version]
    md = read_model_description(str(folder))
    done = subprocess.run([str(probe), str(binary(folder, version)), version[0], md.guid],
                          capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"},
                          timeout=60)
    assert done.returncode == 0 and done.stdout == "status 0\n", (done.stdout, done.stderr)


# ---------------------------------------------------------------------------- same bits

def plant_inputs(k: int) -> list[float]:
    s = np.sin(0.013 * k)
    # open loop: moments of zero mean keep the attitude bounded (a few degrees)
    return [7.2594 + 0.6 * s, 0.002 * np.sin(0.021 * k), -0.0015 * np.sin(0.031 * k),
            0.001 * np.cos(0.017 * k), 0.05 * s, -0.04 * s, 0.03 * np.cos(0.005 * k),
            0.01 * np.sin(0.041 * k) * (k > 2000), -0.008 * np.sin(0.027 * k) * (k > 1500),
            0.004 * np.cos(0.033 * k) * (k > 3000)]


def hinf_inputs(k: int) -> list[float]:
    s = np.sin(0.011 * k)
    return [0.05 * s, -0.04 * np.cos(0.007 * k), 1.0 + 0.1 * s, 0.03 * np.sin(0.019 * k),
            -0.02 * s, 0.5 + 0.05 * np.cos(0.003 * k), 0.2 * np.cos(0.023 * k), -0.1 * s,
            0.05 * np.sin(0.029 * k)]


def wind_inputs(k: int) -> list[float]:
    return [0.5 * np.sin(0.003 * k), -0.4 * np.cos(0.002 * k), 0.1 * np.sin(0.005 * k)]


def esspc_inputs(k: int) -> list[float]:
    """A measured state near the paper's helix (12 values: position, velocity, angles,
    rates), with wiggles so that every sample sees another error."""
    t = k * 1e-3
    w = 0.01 * np.sin(3.1 * t)
    return [0.5 * np.cos(t / 2) + w, 0.5 * np.sin(t / 2) - w, 0.5 + 0.1 * t + 0.5 * w,
            -0.25 * np.sin(t / 2), 0.25 * np.cos(t / 2), 0.1 + 0.03 * np.cos(3.1 * t),
            0.02 * np.sin(1.3 * t), -0.02 * np.cos(1.1 * t), 0.5 + 0.02 * t,
            0.03 * np.cos(1.3 * t), 0.02 * np.sin(1.1 * t), 0.02]


WAYPOINTS = Path(__file__).resolve().parents[2] / "scenarios" / "tracking" / "slalom.csv"


RUNS = {
    "QuadrotorPlant": {
        "inputs": [v.name for v in plant_fmu.INPUTS], "make": plant_inputs,
        "outputs": [v.name for v in plant_fmu.OUTPUTS + plant_fmu.ROTOR_OUTPUTS] + ["hover_thrust"],
        "cases": {"paper": {}, "rotor mode": {"rotor_mode": True},
                  "saturated rotors": {"rotor_mode": True, "thrust_max": 2.0, "thrust_min": 1.5},
                  "sub-steps": {"internal_step": 3e-4, "m": 0.9, "Izz": 0.01}},
    },
    "HinfAttitudeController": {
        "inputs": [v.name for v in hinf_fmu.INPUTS], "make": hinf_inputs,
        "outputs": [v.name for v in hinf_fmu.OUTPUTS] + ["kd", "ki"],
        "cases": {"paper": {}, "torque limits": {"torque_limits": True, "anti_windup": True,
                                                 "tau_max_phi": 0.004, "tau_max_theta": 0.003},
                  "other tuning": {"ref_filter_omega": 55.0, "ref_filter_zeta": 0.7,
                                   "w1": 0.07, "wu": 0.9}},
    },
    "ESSPCController": {
        "inputs": [v.name for v in esspc_fmu.INPUTS], "make": esspc_inputs,
        "outputs": [v.name for v in esspc_fmu.OUTPUTS] + ["prediction_time_z",
                                                          "prediction_time_xy"],
        "cases": {"paper": {}, "fast samples": {"sample_time": 0.01},
                  "hover": {"trajectory": "hover", "sample_time": 0.02},
                  "circle": {"trajectory": "circle", "sample_time": 0.05, "traj_omega": 0.8},
                  "figure eight": {"trajectory": "figure_eight", "traj_radius": 1.0,
                                   "traj_omega": 0.4, "sample_time": 0.02},
                  "way-points": {"trajectory": "waypoints", "waypoints_file": str(WAYPOINTS),
                                 "sample_time": 0.02},
                  "enhanced": {"sample_time": 0.1, "N2_z": 14, "Nu_z": 14, "N2_xy": 14,
                               "Nu_xy": 14, "feedforward_lead": 0.1,
                               "disturbance_observer": True, "observer_time_constant": 0.3}},
    },
    "WindDisturbance": {
        "inputs": [v.name for v in wind_fmu.INPUTS], "make": wind_inputs,
        "outputs": [v.name for v in wind_fmu.OUTPUTS],
        "cases": {"calm": {},
                  "turbulence and gust": {"sigma_u": 1.2, "sigma_v": 0.9, "sigma_w": 0.6,
                                          "mean_wind_x": 4.0, "mean_wind_y": -1.5,
                                          "turbulence_airspeed": 4.3, "seed": 12345,
                                          "gust_start": 1.0, "gust_duration": 1.5,
                                          "gust_y": 2.0, "linear_drag_x": 0.1}},
    },
}
MODULES = {"QuadrotorPlant": plant_fmu, "HinfAttitudeController": hinf_fmu,
           "ESSPCController": esspc_fmu, "WindDisturbance": wind_fmu}
#: per FMU: a fixed parameter, and a value out of its range with the message it gives
FIXED = {"QuadrotorPlant": "m", "HinfAttitudeController": "w1", "ESSPCController": "m",
         "WindDisturbance": "air_density"}
BAD = {"QuadrotorPlant": ("m", 0.0, "parameter 'm' must be a finite number > 0, got 0.0"),
       "HinfAttitudeController": ("w1", -1.0,
                                  "parameter 'w1' must be a finite number > 0, got -1.0"),
       "ESSPCController": ("Rz", 0.0, "parameter 'Rz' must be a finite number > 0, got 0.0"),
       "WindDisturbance": ("sigma_w", -1.0,
                           "parameter 'sigma_w' must be a finite number >= 0, got -1.0")}
STEPS, H = 4000, 1e-3
#: a rotor fault in the middle of the rotor-mode runs (a tunable parameter)
FAULT_STEP, FAULT = 3700, {"rotor_efficiency_2": 0.9}


def run_native(folder, version, name, params, h=H, steps=STEPS, library=None) -> np.ndarray:
    spec = RUNS[name]
    inst = Native(folder, version, library=library)
    assert inst.init(**params) == OK, inst.errors()
    rows = [inst.get_real(*spec["outputs"])[1]]
    for k in range(steps):
        assert inst.set_reals(spec["inputs"], spec["make"](k)) == OK
        if name == "QuadrotorPlant" and params.get("rotor_mode") and k == FAULT_STEP:
            assert inst.set_real(**FAULT) == OK
        assert inst.step(k * h, h) == OK, inst.errors()
        status, values = inst.get_real(*spec["outputs"])
        assert status == OK
        rows.append(values)
    inst.free()
    return np.array(rows)


def run_pythonfmu(path, name, params, h=H, steps=STEPS) -> np.ndarray:
    spec = RUNS[name]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="py")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for key, value in params.items():
        setter = fmu.setBoolean if isinstance(value, bool) else \
            fmu.setInteger if isinstance(value, int) else \
            fmu.setString if isinstance(value, str) else fmu.setReal
        setter([vr[key]], [value])
    fmu.exitInitializationMode()
    inputs, outputs = [vr[n] for n in spec["inputs"]], [vr[n] for n in spec["outputs"]]
    rows = [fmu.getReal(outputs)]
    for k in range(steps):
        fmu.setReal(inputs, spec["make"](k))
        if name == "QuadrotorPlant" and params.get("rotor_mode") and k == FAULT_STEP:
            fmu.setReal([vr[n] for n in FAULT], list(FAULT.values()))
        fmu.doStep(k * h, h)
        rows.append(fmu.getReal(outputs))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(rows)


def run_python_model(name, params, monkeypatch, steps=STEPS) -> np.ndarray:
    """The Python model (QUADCOSIM_KERNELS=python: no C at all) stepped as the FMU steps it."""
    monkeypatch.setenv("QUADCOSIM_KERNELS", "python")
    spec = RUNS[name]
    module = MODULES[name]
    values = {v.name: v.start for v in module.PARAMETERS} | params
    model = module.build_model(values)
    assert type(model).__module__.endswith(("models.plant", "models.hinf", "models.wind",
                                            "models.esspc"))
    rows = []
    if name == "ESSPCController":  # samples every T / h steps, holds in between
        period = values["sample_time"]
        ratio = round(period / H)
        calculated = [values["N2_z"] * period, values["N2_xy"] * period]

        def esspc(t, u):
            o = model.compute(t, u)
            return [o.U1, o.phi_ref, o.theta_ref, o.psi_ref, o.x_ref, o.y_ref, o.z_ref,
                    o.U1_ref, o.ux, o.uy]

        saved = model.get_state()
        held = esspc(0.0, [0.0] * 12)  # the preview at t0 from the start inputs
        model.set_state(saved)
        rows.append(held + calculated)
        for k in range(steps):
            if k % ratio == 0:
                held = esspc(0.0 + (k // ratio) * period, spec["make"](k))
            rows.append(held + calculated)
        return np.array(rows)
    if name == "WindDisturbance":
        def wind(t, u):
            air = model.sample(t, u)
            return [*air["force"], *air["wind"]]

        saved = model.get_state()
        rows.append(wind(0.0, [0.0, 0.0, 0.0]))  # the preview at t0 from the start inputs
        model.set_state(saved)
        period = values["sample_time"]
        rows += [wind(0.0 + k * period, spec["make"](k)) for k in range(steps)]
        return np.array(rows)
    if name == "QuadrotorPlant":
        hover = values["m"] * values["g"]
        rows.append([*model.state, 0.0, 0.0, 0.0, 0.0, hover])
        for k in range(steps):
            u = spec["make"](k)
            if params.get("rotor_mode") and k == FAULT_STEP:
                efficiency = [values[f"rotor_efficiency_{i}"] for i in range(1, 5)]
                efficiency[1] = FAULT["rotor_efficiency_2"]
                model.set_rotor_efficiency(tuple(efficiency))
            state = model.step(H, u[0], tuple(u[1:4]), tuple(u[4:7]), tuple(u[7:10]))
            thrusts = model.last_allocation.thrusts if model.last_allocation else (0.0,) * 4
            rows.append([*state, *thrusts, hover])
        return np.array(rows)
    kd, ki = model.params.kd, model.params.ki

    def sample(u):
        integral = list(model.integral)
        tau = model.compute(tuple(u[0:3]), tuple(u[3:6]), tuple(u[6:9]))
        return [*tau, *model.last_reference[0], *integral, kd, ki]

    saved = model.get_state()
    rows.append(sample([0.0] * 9))  # the preview at t0 from the start inputs (all 0)
    model.set_state(saved)
    for k in range(steps):
        rows.append(sample(spec["make"](k)))
    return np.array(rows)


@pytest.mark.parametrize("name", NAMES)
def test_same_bits_native_fmi2_fmi3_pythonfmu_and_python(name, extracted, fmus, monkeypatch):
    for label, params in RUNS[name]["cases"].items():
        fmi2 = run_native(extracted[name, "2.0"], "2.0", name, params)
        fmi3 = run_native(extracted[name, "3.0"], "3.0", name, params)
        pythonfmu = run_pythonfmu(fmus[name], name, params)
        python = run_python_model(name, params, monkeypatch)
        assert np.all(np.isfinite(fmi2)), label
        assert np.array_equal(bits(fmi2), bits(fmi3)), label
        assert np.array_equal(bits(fmi2), bits(pythonfmu)), (label, np.abs(fmi2 - pythonfmu).max())
        assert np.array_equal(bits(fmi2), bits(python)), (label, np.abs(fmi2 - python).max())
        assert np.ptp(fmi2[:, 0]) > 0, label  # the outputs moved


def test_sampled_data_between_samples_same_bits(extracted, fmus):
    """The H∞ controller with T = 4 ms stepped at 1 ms (it samples every fourth step and holds
    its outputs in between) and at 2 ms: the same in both versions and in the pythonfmu FMU."""
    name = "HinfAttitudeController"
    for h in (1e-3, 2e-3):
        params = {"sample_time": 4e-3}
        fmi2 = run_native(extracted[name, "2.0"], "2.0", name, params, h=h, steps=2000)
        fmi3 = run_native(extracted[name, "3.0"], "3.0", name, params, h=h, steps=2000)
        pythonfmu = run_pythonfmu(fmus[name], name, params, h=h, steps=2000)
        assert np.array_equal(bits(fmi2), bits(fmi3))
        assert np.array_equal(bits(fmi2), bits(pythonfmu))
        held = np.all(np.diff(fmi2[1:, 0]) == 0.0)
        assert not held and np.count_nonzero(np.diff(fmi2[1:, 0])) <= 2000 * h / 4e-3


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_fmpy_simulate_fmu_equals_the_pythonfmu_fmu(native_fmus, fmus, name, version):
    spec = RUNS[name]
    times = np.arange(0.0, 2.0001, 0.25)
    columns = spec["inputs"][:3]
    table = np.array([(t, *spec["make"](int(t * 1000))[:3]) for t in times],
                     dtype=[("time", float)] + [(c, float) for c in columns])
    options = dict(start_time=0.0, stop_time=2.0, step_size=1e-3, output_interval=1e-3,
                   input=table, output=spec["outputs"][:6])
    native = simulate_fmu(str(native_fmus[name, version]), **options)
    reference = simulate_fmu(str(fmus[name]), **options)
    assert len(native) == 2001
    for column in spec["outputs"][:6]:
        assert np.array_equal(bits(native[column]), bits(reference[column])), column


def test_the_constrained_esspc_solves_its_qp_with_daqp_from_its_sources(extracted, fmus):
    """The constrained mode's QP is DAQP compiled from the daqp source distribution's csrc/
    (the native FMU has no Python to call the daqp wheel, which the pythonfmu FMU calls): the
    same bits in both FMI versions, and the pythonfmu FMU's solution to rounding (the wheel is
    compiled with -O3 -fassociative-math; models/native/esspc_kernel.c)."""
    name = "ESSPCController"
    params = {"constrained": True, "U1_max": 7.1, "max_tilt": 0.008, "sample_time": 0.02}
    fmi2 = run_native(extracted[name, "2.0"], "2.0", name, params)
    fmi3 = run_native(extracted[name, "3.0"], "3.0", name, params)
    pythonfmu = run_pythonfmu(fmus[name], name, params)
    assert np.array_equal(bits(fmi2), bits(fmi3))
    bounds_hit = (np.count_nonzero(fmi2[1:, 0] == 7.1),
                  np.count_nonzero(np.abs(fmi2[1:, 8]) == np.sin(0.008)))
    assert min(bounds_hit) > 100, bounds_hit  # both bounds active at many samples
    assert np.allclose(fmi2, pythonfmu, rtol=1e-9, atol=1e-12), np.abs(fmi2 - pythonfmu).max()


BAD_WAYPOINTS = {
    "header": "time,x,y,z\n0,0,0,0\n1,1,1,1\n",
    "length": "t,x,y,z\n0,0,0,0\n1,1,1\n",
    "number": "t,x,y,z,yaw\n0,0,0,0,0\n1,1,x,1,0\n",
    "one": "# a comment\n\nt,x,y,z\n0,0,0,0\n",
    "order": "t,x,y,z\n0,0,0,0\n2,1,1,1\n2,2,2,2\n",
    "infinite": "t,x,y,z\n0,0,0,0\n1,inf,1,1\n",
}


@pytest.mark.parametrize("case", sorted(BAD_WAYPOINTS) + ["missing", "empty name"])
def test_bad_way_point_files_give_the_pythonfmu_messages(case, extracted, fmus, tmp_path,
                                                          Instance):
    name = "ESSPCController"
    path = tmp_path / f"{case}.csv"
    if case in BAD_WAYPOINTS:
        path.write_text(BAD_WAYPOINTS[case])
    params = {"trajectory": "waypoints",
              "waypoints_file": "" if case == "empty name" else str(path)}
    reference = Instance(fmus[name])
    reference.fmu.setupExperiment(startTime=0.0)
    reference.fmu.enterInitializationMode()
    reference.set(**params)
    with pytest.raises(FMICallException, match="status 3"):
        reference.fmu.exitInitializationMode()
    expected = reference.errors()[0]
    reference.free()
    for version in VERSIONS:
        inst = Native(extracted[name, version], version)
        assert inst.init(**params) == ERROR
        assert inst.errors()[0] == expected, (version, inst.errors())
        inst.free()


# ----------------------------------------------------------------- model descriptions

def test_the_adapters_use_the_tables_of_fmus_variables():
    """One table per FMU (fmus/variables.py): the pythonfmu adapters' variables and
    descriptions are those the native FMUs are generated from."""
    classes = {"QuadrotorPlant": plant_fmu.QuadrotorPlant,
               "HinfAttitudeController": hinf_fmu.HinfAttitudeController,
               "ESSPCController": esspc_fmu.ESSPCController,
               "WindDisturbance": wind_fmu.WindDisturbance}
    for name in NAMES:
        assert classes[name].VARIABLES == INTERFACES[name].variables, name
        assert classes[name].description == INTERFACES[name].description, name
        assert classes[name].SAMPLE_PERIOD_PARAMETER == INTERFACES[name].sample_period_parameter


def _facts(md) -> list[tuple]:
    return [(v.name, v.valueReference, v.causality, v.variability, v.initial,
             v.type.replace("Float64", "Real").replace("Int32", "Integer"), v.start, v.unit,
             v.declaredType.name if v.declaredType else None, v.min, v.max,
             v.description.replace("fmi3DoStep", "fmi2DoStep"))
            for v in md.modelVariables if v.name != "time"]


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_the_model_description_states_what_the_pythonfmu_fmus_do(native_fmus, fmus, name,
                                                                  version):
    native = read_model_description(str(native_fmus[name, version]))
    reference = read_model_description(str(fmus[name]))
    assert _facts(native) == _facts(reference)
    assert native.description == reference.description and native.modelName == name
    assert (native.defaultExperiment.stepSize, native.defaultExperiment.stopTime) == \
        (reference.defaultExperiment.stepSize, reference.defaultExperiment.stopTime)
    def units(md):
        return [(u.name, *(getattr(u.baseUnit, a, None) for a in
                           ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")))
                for u in md.unitDefinitions]

    assert units(native) == units(reference)
    assert [(t.name, t.quantity, t.unit) for t in native.typeDefinitions] == \
        [(t.name, t.quantity, t.unit) for t in reference.typeDefinitions]
    assert [c.name for c in native.logCategories] == [c.name for c in reference.logCategories]

    def structure(md):
        return ([(u.variable.name, [d.name for d in u.dependencies]) for u in md.outputs],
                [(u.variable.name, None if u.dependencies is None else
                  [d.name for d in u.dependencies]) for u in md.initialUnknowns])

    assert structure(native) == structure(reference)
    with zipfile.ZipFile(native_fmus[name, version]) as a, zipfile.ZipFile(fmus[name]) as b:
        assert sample_period_parameter(a.read("modelDescription.xml")) == \
            sample_period_parameter(b.read("modelDescription.xml"))
        assert a.read("modelDescription.xml") == model_description(
            INTERFACES[name], version,
            native_build.compiled_files(name, version, native_build.daqp_sources()))
    if version == "3.0":
        time = native.modelVariables[-1]
        assert (time.name, time.causality, time.valueReference) == \
            ("time", "independent", len(INTERFACES[name].variables))


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_documented_parameter_ranges_are_what_the_native_fmu_enforces(native_fmus, extracted,
                                                                       name, version):
    with zipfile.ZipFile(native_fmus[name, version]) as zf:
        text = zf.read("documentation/index.html").decode()
    assert "No Python" in text or "no Python" in text
    assert f"<code>{short(version)}DoStep</code>" in text
    parsed = _Page()
    parsed.feed(text)
    assert parsed.ranges
    for row in parsed.ranges:
        inst = Native(extracted[name, version], version)
        values = {k: v == "true" for k, v in
                  (item.split("=") for item in filter(None, [row.get("with")]))}
        convert = {"Integer": int, "Int32": int, "String": str}.get(inst.types[row["parameter"]],
                                                                     float)
        values[row["parameter"]] = convert(row["invalid"])
        assert inst.init(**values) == ERROR, row
        stem = row["parameter"].rstrip("0123456789").rstrip("_")
        assert any(f"'{stem}" in m for m in inst.errors()), (row, inst.errors())
        inst.free()


# ------------------------------------------------------------------- the state machine

@pytest.fixture(params=CASES, ids=IDS)
def case(request, extracted):
    name, version = request.param
    return name, version, extracted[name, version]


def steps(inst, start: int, n: int, name: str, h: float = H) -> np.ndarray:
    spec = RUNS[name]
    rows = []
    for k in range(start, start + n):
        assert inst.set_reals(spec["inputs"], spec["make"](k)) == OK
        assert inst.step(k * h, h) == OK, inst.errors()
        rows.append(inst.get_real(*spec["outputs"])[1])
    return np.array(rows)


def test_misuse_is_refused_with_a_message_and_changes_nothing(case):
    name, version, folder = case
    fmi = short(version)
    inst = Native(folder, version)
    assert inst.step(0.0, H) == ERROR
    assert f"{fmi}DoStep is not allowed in state Instantiated" in inst.errors()[-1]
    assert inst.get_real(RUNS[name]["outputs"][0])[0] == ERROR  # not before initialization
    assert inst.terminate() == ERROR
    assert inst.init() == OK, inst.errors()
    assert inst.exit_initialization() == ERROR and "not allowed in state Step Mode" in \
        inst.errors()[-1]
    first = steps(inst, 0, 50, name)
    parameter = FIXED[name]
    output = RUNS[name]["outputs"][0]
    refused = [
        (lambda: inst.set_real(**{parameter: 1.0}), "is fixed and cannot be changed"),
        (lambda: inst.set_real(**{output: 1.0}), f"output '{output}' cannot be set"),
        (lambda: inst.set_real(**{RUNS[name]["inputs"][0]: float("nan")}), "must be finite"),
        (lambda: inst.set_reals([999], [1.0]), "value references [999] are not"),
        (lambda: inst.get_real(999)[0], "value references [999] are not"),
        (lambda: inst.set_boolean(**{RUNS[name]["inputs"][0]: True}), "are not Boolean"),
        (lambda: inst.step(0.5, H), "DoStep at t = 0.5 s, but the FMU is at t = "),
        (lambda: inst.step(0.05, -H), "must be a finite number > 0"),
        (lambda: inst.step(0.05, float("inf")), "must be a finite number > 0"),
        (lambda: inst.call("GetReal" if version == "2.0" else "GetFloat64", None,
                           ctypes.c_size_t(2), None, *([ctypes.c_size_t(2)]
                                                       if version == "3.0" else [])),
         "must not be NULL"),
        (lambda: inst.call("SetDebugLogging", ctypes.c_int(1), ctypes.c_size_t(1),
                           (ctypes.c_char_p * 1)(b"noSuchCategory")), "unknown log category"),
        (lambda: inst.call("GetDirectionalDerivative", *([None] * (6 if version == "2.0"
                                                                   else 8))),
         "is not supported"),
    ]
    if INTERFACES[name].sample_period_parameter:
        refused.append((lambda: inst.step(0.05, 0.7e-3), "does not divide sample_time"))
    for call, message in refused:
        assert call() == ERROR, message
        assert message in inst.errors()[-1], (message, inst.errors()[-1])
    # refusals changed nothing: the run goes on as a clean twin's
    rest = steps(inst, 50, 50, name)
    twin = Native(folder, version, name="twin")
    assert twin.init() == OK
    assert np.array_equal(bits(np.vstack([first, rest])), bits(steps(twin, 0, 100, name)))
    assert inst.terminate() == OK and inst.step(0.1, H) == ERROR
    assert "not allowed in state Terminated" in inst.errors()[-1]
    assert inst.get_real(output)[0] == OK  # values can be read after the end
    inst.free()
    twin.free()


def test_a_failure_of_the_model_refuses_later_steps_until_reset(case):
    name, version, folder = case
    inst = Native(folder, version)
    parameter, value, expected = BAD[name]
    assert inst.init(**{parameter: value}) == ERROR
    assert expected in inst.errors()
    assert inst.step(0.0, H) == ERROR
    assert f"not allowed after an error ({expected})" in inst.errors()[-1]
    assert inst.reset() == OK and inst.init() == OK, inst.errors()
    assert steps(inst, 0, 10, name).shape == (10, len(RUNS[name]["outputs"]))
    inst.free()


def test_a_bad_parameter_read_in_initialization_mode_can_be_corrected(case):
    name, version, folder = case
    inst = Native(folder, version)
    calculated = {"QuadrotorPlant": "hover_thrust", "HinfAttitudeController": "kd",
                  "ESSPCController": "prediction_time_z", "WindDisturbance": "dist_fx"}[name]
    parameter, bad, _ = BAD[name]
    assert inst.enter_initialization() == OK
    assert inst.set_real(**{parameter: bad}) == OK
    assert inst.get_real(calculated)[0] == ERROR  # computed on demand: the model refuses it
    assert inst.set_real(**{parameter: 0.5}) == OK
    status, (value,) = inst.get_real(calculated)
    assert status == OK and np.isfinite(value)
    assert inst.exit_initialization() == OK
    inst.free()


def test_fmu_states_restore_the_run_and_a_bad_or_foreign_state_is_an_error(case, extracted):
    name, version, folder = case
    inst = Native(folder, version)
    assert inst.init() == OK
    steps(inst, 0, 100, name)
    status, state = inst.get_state()
    assert status == OK and state
    after = steps(inst, 100, 200, name)
    assert inst.set_state(state) == OK
    assert np.array_equal(bits(steps(inst, 100, 200, name)), bits(after))
    status, blob = inst.serialize(state)
    assert status == OK and blob[:7] == b"QCFMUST"
    fresh = Native(folder, version, name="fresh")
    status, copy = fresh.deserialize(blob)
    assert status == OK and fresh.set_state(copy) == OK
    assert np.array_equal(bits(steps(fresh, 100, 200, name)), bits(after))

    other_name = next(n for n in NAMES if n != name)
    other = Native(extracted[other_name, version], version, name="other")
    assert other.init() == OK
    _, foreign = other.serialize(other.get_state()[1])
    other_version = "3.0" if version == "2.0" else "2.0"
    twin = Native(extracted[name, other_version], other_version, name="twin")
    _, other_flavour = twin.serialize(twin.get_state()[1])
    corrupt = bytearray(blob)
    corrupt[len(blob) // 2] ^= 0x40
    for data, message in [(b"", "not an FMU state"), (b"garbage" * 3, "not an FMU state"),
                          (os.urandom(len(blob)), "not an FMU state"),
                          (blob[:-5], "truncated"), (blob + b"\0", "truncated"),
                          (bytes(corrupt), "corrupt"), (foreign, "of another FMU"),
                          (other_flavour, "of another FMU")]:
        status, _ = fresh.deserialize(data)
        assert status == ERROR, message
        assert message in fresh.errors()[-1], (message, fresh.errors()[-1])
        assert not any(s >= 4 for s, _, _ in fresh.messages)  # never fmi2Fatal
    garbage = ctypes.create_string_buffer(os.urandom(4096), 4096)
    assert fresh.set_state(ctypes.addressof(garbage)) == ERROR
    assert fresh.set_state(None) == ERROR
    assert fresh.free_state(ctypes.addressof(garbage)) == ERROR
    # refused, every one: the state restored again, the run goes on as before
    assert fresh.set_state(copy) == OK
    assert np.array_equal(bits(steps(fresh, 100, 200, name)), bits(after))
    for s in (state, copy):
        assert inst.free_state(s) == OK
    for i in (inst, fresh, other, twin):
        i.free()


def test_a_wrong_token_or_interface_type_is_refused_at_instantiation(case):
    name, version, folder = case
    inst = Native(folder, version, token="{00000000-0000-0000-0000-000000000000}")
    assert not inst.c
    assert "is not the one of this FMU's binary" in inst.errors()[-1]
    lib = inst.lib
    if version == "3.0":
        f = lib.fmi3InstantiateModelExchange
        f.restype = ctypes.c_void_p
        assert f(b"me", b"x", b"", False, False, None, None) is None
        assert Native(folder, version).call("EnterStepMode") == ERROR
        probe = Native(folder, version)
        for function in ("GetNumberOfContinuousStates", "EnterEventMode",
                         "EnterConfigurationMode", "UpdateDiscreteStates"):
            assert probe.call(function, *([None] * 6)) == ERROR
            assert "is not supported" in probe.errors()[-1]
        vrs = (ctypes.c_uint * 1)(0)
        assert probe.call("GetFloat32", vrs, ctypes.c_size_t(1),
                          (ctypes.c_float * 1)(), ctypes.c_size_t(1)) == ERROR
        probe.free()
    assert Native(folder, version, token="").c is None
    # a NULL instance is an Error, not a crash
    null = Native(folder, version)
    null.free()
    null.c = None
    assert null.step(0.0, H) == ERROR and null.reset() == ERROR


FUZZ = r"""
import ctypes, random, sys
sys.path.insert(0, {tests!r})
from native_calls import Native
folder, version, seed = {folder!r}, {version!r}, {seed}
rng = random.Random(seed)
inst = Native(folder, version)
names = list(inst.vr)
values = [0.0, 1e-3, -1.0, 2.0, 1e300, float("nan"), float("inf"), 0.5e-3, 4e-3]
states = []
for i in range(2500):
    pick = rng.randrange(19)
    some = rng.sample(names, rng.randrange(1, 4)) + ([rng.choice([999, 2**31, 2**32 - 1])]
                                                    if rng.random() < 0.2 else [])
    if pick == 0: inst.enter_initialization(rng.choice(values))
    elif pick == 1: inst.exit_initialization()
    elif pick == 2: inst.step(rng.choice([0.0, 1e-3, 2e-3, -1.0]), rng.choice(values))
    elif pick == 3: inst.set_reals(some, [rng.choice(values) for _ in some])
    elif pick == 4: inst.get_real(*some)
    elif pick == 5: inst.set_boolean(**{{n: rng.random() < 0.5 for n in some
                                         if isinstance(n, str)}})
    elif pick == 6: inst.get_boolean(*some)
    elif pick == 7:
        status, s = inst.get_state()
        if s: states.append(s)
    elif pick == 8 and states: inst.set_state(rng.choice(states))
    elif pick == 9 and states: inst.free_state(states.pop(rng.randrange(len(states))))
    elif pick == 10 and states:
        status, blob = inst.serialize(rng.choice(states))
        blob = bytearray(blob)
        for _ in range(rng.randrange(3)):
            if blob: blob[rng.randrange(len(blob))] = rng.randrange(256)
        status, s = inst.deserialize(bytes(blob[:rng.randrange(len(blob) + 2)]
                                           if rng.random() < 0.3 else blob))
        if s: states.append(s)
    elif pick == 11: inst.reset()
    elif pick == 12: inst.terminate()
    elif pick == 13: inst.call("SetDebugLogging", ctypes.c_int(rng.random() < 0.5),
                               ctypes.c_size_t(0), None)
    elif pick == 14: inst.init(**{{n: rng.choice(values) for n in names[-6:]
                                   if inst.types[n] == "Real"}})
    elif pick == 15: inst.step(inst.get_real("time")[1][0] if version == "3.0" else 0.0, 1e-3)
    elif pick == 16: inst.deserialize(bytes(rng.randrange(256) for _ in range(rng.randrange(400))))
    elif pick == 17:
        inst.free()
        inst = Native(folder, version)
        states = [s for s in states if False]
    else: inst.call("SetDebugLogging", ctypes.c_int(1), ctypes.c_size_t(2),
                    (ctypes.c_char_p * 2)(b"logAll", None))
print("survived", len(inst.messages))
"""


@pytest.mark.parametrize("seed", [1, 2])
def test_random_call_sequences_never_crash(case, seed, tmp_path):
    name, version, folder = case
    code = FUZZ.format(tests=str(Path(__file__).parent), folder=str(folder), version=version,
                       seed=seed)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0 and done.stdout.startswith("survived"), \
        (done.returncode, done.stdout[-2000:], done.stderr[-2000:])


# --------------------------------------------------------------------------- from source

def compile_sources(fmu: Path, folder: Path, platform: str, version: str) -> Path:
    """``sources/`` of ``fmu`` alone in an empty folder, compiled by the documented line."""
    folder.mkdir()
    with zipfile.ZipFile(fmu) as zf:
        for member in zf.namelist():
            if member.startswith("sources/"):
                (folder / Path(member).name).write_bytes(zf.read(member))
    name = read_model_description(str(fmu)).coSimulation.modelIdentifier
    output = f"{name}.{'so' if platform == 'linux' else 'dll'}"
    compiler = "cc" if platform == "linux" else native_build.WINDOWS_COMPILER
    files = native_build.compiled_files(name, version, native_build.daqp_sources())
    subprocess.run(native_build.compile_command(compiler, platform, version, output, files),
                   cwd=folder, check=True, capture_output=True)
    return folder / output


PLATFORMS = (("linux", "so"), ("windows", "dll"))


@pytest.fixture(scope="module")
def from_sources(native_fmus, tmp_path_factory) -> dict[tuple[str, str, str], Path]:
    """(FMU name, FMI version, platform) → its binary compiled from ``sources/`` alone, every
    one compiled at once, one per core (they are separate compiler processes)."""
    root = tmp_path_factory.mktemp("from-sources")
    jobs = [(name, version, platform) for name, version in CASES for platform, _ in PLATFORMS]

    def compile_one(job):
        name, version, platform = job
        return compile_sources(native_fmus[name, version],
                               root / f"{name}-{short(version)}-{platform}", platform, version)

    with ThreadPoolExecutor(os.cpu_count() or 1) as pool:
        return dict(zip(jobs, pool.map(compile_one, jobs)))


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_sources_alone_give_the_same_binary(from_sources, extracted, name, version):
    for platform, extension in PLATFORMS:
        built = from_sources[name, version, platform]
        shipped = extracted[name, version] / "binaries" / \
            native_build.PLATFORM_FOLDERS[version, platform] / f"{name}.{extension}"
        assert built.read_bytes() == shipped.read_bytes(), platform


#: The FMUs FMPy's CMake build is tried on: the E-SSPC, whose sources/ hold the most (DAQP's
#: files, the way-point reader), and the plant, in both FMI versions. Every FMU's sources/
#: compiled by their own command give the shipped binary byte for byte (above).
CMAKE_CASES = [(name, version) for name in ("ESSPCController", "QuadrotorPlant")
               for version in VERSIONS]


@pytest.mark.parametrize("name, version", CMAKE_CASES,
                         ids=[f"{n}-fmi{v[0]}" for n, v in CMAKE_CASES])
def test_fmpy_cmake_build_of_the_sources_gives_the_same_bits(native_fmus, extracted, tmp_path,
                                                             name, version):
    """FMPy's build_platform_binary (CMake, its own flags: Release, -O3) from sources/: another
    binary, the same bits over a whole run."""
    from fmpy.build import build_platform_binary

    if shutil.which("cmake") is None:
        pytest.fail("the from-source test needs cmake (Debian's cmake package)")
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(native_fmus[name, version]) as zf:
        zf.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "cmake")
    compiled = binary(unzipped, version)
    assert compiled.is_file()
    params = list(RUNS[name]["cases"].values())[-1]  # the most involved case
    library = ctypes.CDLL(str(compiled))
    ours = run_native(extracted[name, version], version, name, params, steps=1500)
    theirs = run_native(unzipped, version, name, params, steps=1500, library=library)
    assert np.array_equal(bits(ours), bits(theirs))


def test_the_build_command_is_cached_reproducible_and_validated(native_fmus, tmp_path, capsys):
    """A second build is a no-op; ``quadcosim build --flavour native`` elsewhere writes
    DIR/native/fmi2|fmi3/ with the same archives, byte for byte, and no pythonfmu FMU;
    ``quadcosim validate`` checks and runs FMUs of both FMI versions. (One build elsewhere
    serves the three checks: it is the slowest step of this file.)"""
    from quadcosim.cli import main

    lines = []
    native_build.build_native(native_build.DEFAULT_OUT, log=lines.append)
    assert all("up to date" in line for line in lines) and len(lines) == len(CASES), lines
    for version in ("2.0", "3.0"):  # a run of one flavour checks its FMI version's FMUs only
        lines.clear()
        paths = native_build.build_native(native_build.DEFAULT_OUT, log=lines.append,
                                          versions=(version,))
        assert paths == {key: path for key, path in native_fmus.items() if key[1] == version}
        assert len(lines) == len(paths) == len(CASES) // 2, lines
    with pytest.raises(ValueError, match="4.0"):
        native_build.build_native(native_build.DEFAULT_OUT, versions=("4.0",))
    assert main(["build", "--flavour", "native", "--out", str(tmp_path)]) == 0
    built = capsys.readouterr().out
    assert sum(line.startswith("built ") for line in built.splitlines()) == len(CASES), built
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.glob("native/fmi*/*.fmu")) \
        == sorted(f"native/{short(v)}/{n}.fmu" for n, v in CASES)
    assert not list(tmp_path.glob("*.fmu"))  # no pythonfmu FMU with --flavour native
    for (name, version), path in native_fmus.items():
        elsewhere = tmp_path / "native" / short(version) / f"{name}.fmu"
        assert path.read_bytes() == elsewhere.read_bytes(), (name, version)
    assert main(["validate", *map(str, native_fmus.values())]) == 0
    assert capsys.readouterr().out.count("no problems (FMPy validation and quadcosim checks "
                                         "and a run)") == len(native_fmus)


def test_generated_files_are_under_the_build_folder_only(native_fmus):
    """config.h, the model descriptions and the copied kernels are generated into the build
    folder, never into the repository's fmus/native."""
    generated = [p for p in Path(native_build.NATIVE_DIR).rglob("*")
                 if p.name in ("config.h", "modelDescription.xml", "buildDescription.xml")
                 or p.suffix == ".inc"]
    assert not generated
    assert all(path.is_relative_to(native_build.DEFAULT_OUT) for path in native_fmus.values())


if __name__ == "__main__":  # pragma: no cover
    print(textwrap.dedent(__doc__))


def test_the_installed_version_is_read_without_importlib_metadata():
    """The DAQP version the build check needs comes from the dist-info folder beside the
    module (a one-file extension module, as daqp is, or a package), the same as
    importlib.metadata's; None for a distribution that is not installed."""
    import importlib.metadata

    for name in ("daqp", "numpy", "fmpy"):
        assert native_build._installed_version(name) == importlib.metadata.version(name), name
    assert native_build._installed_version("quadcosim_no_such_distribution") is None


def test_daqp_sources_from_the_named_archive_whole_or_a_clear_error(tmp_path, monkeypatch):
    """``$QUADCOSIM_DAQP_SDIST`` is unpacked into the cache (two builds at once, as two test
    workers or two commands run them, each get the whole csrc/); a name with no file, or an
    archive that is not the installed version's sdist, is a one-line error, not a download
    whose result is then ignored."""
    from concurrent.futures import ThreadPoolExecutor

    from quadcosim.errors import UserError

    reference = native_build.daqp_sources()
    version = reference.name.removeprefix("daqp-")
    archive = reference.parent / f"daqp-{version}.tar.gz"
    assert archive.is_file()
    monkeypatch.setenv(native_build.DAQP_ENVIRONMENT, str(archive))
    cache = tmp_path / "cache"
    with ThreadPoolExecutor(2) as pool:
        folders = list(pool.map(lambda _: native_build.daqp_sources(cache), range(2)))
    assert folders == [cache / reference.name] * 2

    def files(folder):
        return {p.relative_to(folder).as_posix(): p.read_bytes()
                for p in folder.rglob("*") if p.is_file()}

    assert files(folders[0]) == files(reference) and "csrc/src/daqp.c" in files(reference)
    assert sorted(p.name for p in cache.iterdir()) == [reference.name]  # no staging left

    monkeypatch.setenv(native_build.DAQP_ENVIRONMENT, str(tmp_path / "missing.tar.gz"))
    with pytest.raises(UserError, match=r"QUADCOSIM_DAQP_SDIST = .*missing.tar.gz: no such file"):
        native_build.daqp_sources(tmp_path / "other")
    empty = tmp_path / "empty.tar.gz"
    with tarfile.open(empty, "w:gz"):
        pass
    monkeypatch.setenv(native_build.DAQP_ENVIRONMENT, str(empty))
    with pytest.raises(UserError, match=rf"holds no daqp-{version}/csrc/src/"):
        native_build.daqp_sources(tmp_path / "other")
    (tmp_path / "garbage.tar.gz").write_bytes(b"not a tar")
    monkeypatch.setenv(native_build.DAQP_ENVIRONMENT, str(tmp_path / "garbage.tar.gz"))
    with pytest.raises(UserError, match="not a readable source distribution"):
        native_build.daqp_sources(tmp_path / "other")
