"""The E-SSPC and trajectory kernels (models/native/esspc_kernel.c, trajectory_kernel.c) give
the Python models' bits: every trajectory kind at many instants, the spline's second
derivatives, the horizon problems' matrices up to the longest horizons, sample by sample in
every mode (paper, lead, observer, constrained), and over whole in-process runs of every
scenario in scenarios/ that has the E-SSPC; the header and the ctypes mirror agree."""

from __future__ import annotations

import ctypes
import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from quadcosim.models import esspc, kernels
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.esspc import ESSPCController
from quadcosim.models.metrics import reference_positions
from quadcosim.models.parameters import (
    MAX_HORIZON,
    ESSPCParameters,
    ParameterError,
    enhanced_esspc_parameters,
)
from quadcosim.models.trajectories import (
    FigureEight,
    Helix,
    Hover,
    TrajectorySpec,
    Waypoints,
    circle,
)

from ..conftest import assert_same_run

REPO = Path(__file__).resolve().parents[2]
SLALOM = (REPO / "scenarios" / "tracking" / "slalom.csv").read_text()


def bits(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


def point_bits(point) -> np.ndarray:
    return bits([*point.position, *point.velocity, *point.acceleration, point.yaw])


TRAJECTORIES = {
    "helix": Helix(),
    "circle": circle(radius=1.3, omega=0.7, z=2.0, yaw=-0.4, center_x=0.5),
    "hover": Hover(1.5, -2.0, 3.0, 0.7),
    "figure_eight": FigureEight(amplitude=1.2, omega=0.45, z=1.5, yaw=0.2, center_y=-1.0),
    "waypoints": Waypoints.from_csv_text(SLALOM),
    "waypoints_two_knots_no_yaw": Waypoints([1.0, 3.5], [[0.0, 0.0, 1.0], [2.0, -1.0, 1.5]]),
    "waypoints_four_knots": Waypoints([0.0, 0.7, 1.9, 2.0],
                                      [[0, 0, 1], [1, 2, 1], [-1, 0.5, 2], [0, 0, 1]],
                                      [0.0, 0.5, -0.25, 3.0]),
}


def test_every_trajectory_kind_of_the_specs_is_compiled():
    kinds = {type(TrajectorySpec(kind=kind, waypoints_csv=SLALOM).build())
             for kind in ("helix", "circle", "hover", "figure_eight", "waypoints")}
    assert kinds == set(kernels.TRAJECTORY_KINDS)


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_trajectory_evaluation_is_bit_identical(name):
    trajectory = TRAJECTORIES[name]
    compiled = kernels.CompiledTrajectory(trajectory)
    times = np.concatenate([np.linspace(-3.0, 45.0, 9601), [0.0, -0.0, 1e-300, 1e9]])
    if isinstance(trajectory, Waypoints):  # at, just before and just after every knot
        knots = trajectory.times
        times = np.concatenate([times, knots, np.nextafter(knots, -np.inf),
                                np.nextafter(knots, np.inf)])
    for t in map(float, times):
        assert np.array_equal(point_bits(trajectory.evaluate(t)),
                              point_bits(compiled.evaluate(t))), t
    # the positions of many instants in one call (the tracking metrics' reference)
    python = np.array([trajectory.evaluate(float(t)).position for t in times])
    assert np.array_equal(bits(compiled.positions(times)), bits(python))
    assert np.array_equal(bits(reference_positions(compiled, times)), bits(python))


@pytest.mark.parametrize("name", [n for n in TRAJECTORIES if n.startswith("waypoints")])
def test_spline_second_derivatives_are_bit_identical(name):
    trajectory = TRAJECTORIES[name]
    assert np.array_equal(bits(kernels.CompiledTrajectory(trajectory).second_derivatives),
                          bits(trajectory._second_derivatives))


def test_trajectory_errors_are_the_pythons():
    for trajectory in (Helix(), FigureEight()):
        with pytest.raises(ValueError, match="math domain error"):
            trajectory.evaluate(math.inf)
        with pytest.raises(ValueError, match="math domain error"):
            kernels.CompiledTrajectory(trajectory).evaluate(math.inf)
    spline = TRAJECTORIES["waypoints"]
    with pytest.raises(IndexError):
        spline.evaluate(math.nan)
    with pytest.raises(IndexError):
        kernels.CompiledTrajectory(spline).evaluate(math.nan)
    with pytest.raises(IndexError):
        kernels.CompiledTrajectory(spline).positions(np.array([0.0, math.nan]))
    with pytest.raises(ValueError, match="math domain error"):
        kernels.CompiledTrajectory(Helix()).positions(np.array([math.inf]))
    assert kernels.CompiledTrajectory(spline).evaluate(math.inf) == spline.evaluate(math.inf)
    with pytest.raises(TypeError, match="cannot evaluate"):
        kernels.CompiledTrajectory(type("Custom", (Helix,), {})())


@pytest.mark.parametrize("horizons", [(3, 3, 3, 3), (14, 14, 14, 14), (5, 2, 4, 1),
                                      (MAX_HORIZON, 150, MAX_HORIZON, MAX_HORIZON)])
def test_horizon_problems_are_built_with_the_same_bits(horizons):
    N2_z, Nu_z, N2_xy, Nu_xy = horizons
    params = ESSPCParameters(N2_z=N2_z, Nu_z=Nu_z, N2_xy=N2_xy, Nu_xy=Nu_xy, sample_time=0.13,
                             Qz=(2.0, 0.3), Qxy=(5.0, 1.5, 4.0, 0.7), Rz=0.02, Rxy=(80.0, 95.0))
    python = ESSPCController(params, Helix())
    matrices = kernels.CompiledESSPC(params, Helix()).horizon_matrices()
    for name, problem in (("height", python._height), ("xy", python._xy)):
        M, F, r = matrices[name]
        assert np.array_equal(bits(M), bits(problem.M)), name
        assert np.array_equal(bits(F), bits(problem.F)), name
        assert np.array_equal(bits(r), bits(problem.r)), name


MODES = {
    "paper": ESSPCParameters(),
    "enhanced": enhanced_esspc_parameters(),
    "lead only": ESSPCParameters(feedforward_lead=0.07),
    "observer only": ESSPCParameters(disturbance_observer=True, observer_time_constant=0.3),
    "constrained": ESSPCParameters(constrained=True, U1_min=2.0, U1_max=11.0, max_tilt=0.3),
    "constrained enhanced": dataclasses.replace(enhanced_esspc_parameters(), constrained=True,
                                                U1_min=3.0, U1_max=9.0, max_tilt=0.25),
}


def _states(k: int):
    """Measured states off the reference, some far enough to hit every bound."""
    return (0.5 * math.cos(0.3 * k) + 0.8 * math.sin(0.05 * k), 0.4 * math.sin(0.2 * k),
            1.0 + 0.3 * math.sin(0.11 * k) + 0.5 * (k % 17 == 0),
            0.3 * math.sin(0.13 * k), -0.2 * math.cos(0.07 * k), 0.1 * math.sin(0.31 * k),
            0.1 * math.sin(0.17 * k), -0.08 * math.cos(0.19 * k), 1.0 + 0.2 * math.sin(0.1 * k),
            0.0, 0.0, 0.0)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("trajectory", ["helix", "figure_eight", "waypoints", "hover"])
def test_samples_and_the_observer_state_are_bit_identical(mode, trajectory):
    params, reference = MODES[mode], TRAJECTORIES[trajectory]
    python, compiled = ESSPCController(params, reference), kernels.CompiledESSPC(params,
                                                                                 reference)
    assert python.get_state() == compiled.get_state()
    T = params.sample_time
    for k in range(150):
        t = k * T if k != 60 else 59 * T  # a repeated instant: the observer only records it
        a, b = python.compute(t, _states(k)), compiled.compute(t, _states(k))
        assert np.array_equal(bits(dataclasses.astuple(a)), bits(dataclasses.astuple(b))), k
        assert python.get_state() == compiled.get_state(), k
        if k == 80:  # a restored state continues bit for bit
            saved = compiled.get_state()
            compiled.compute(t + T, _states(3))
            compiled.set_state(saved)
    observer = compiled.observer
    assert (observer is None) == (python.observer is None)
    if observer is not None:
        assert observer.get_state() == python.observer.get_state()


def test_the_fmu_sampler_writes_what_compute_returns():
    params = enhanced_esspc_parameters()
    compiled, reference = (kernels.CompiledESSPC(params, Helix()),
                           kernels.CompiledESSPC(params, Helix()))
    values = (ctypes.c_double * 30)()
    sample = compiled.io_sampler(values, 2, 17)
    for k in range(50):
        values[2:14] = _states(k)
        assert sample(k * params.sample_time)
        out = reference.compute(k * params.sample_time, _states(k))
        assert values[17:27] == [out.U1, out.phi_ref, out.theta_ref, out.psi_ref, out.x_ref,
                                 out.y_ref, out.z_ref, out.U1_ref, out.ux, out.uy]
    values[2] = math.nan  # a non-finite command writes nothing
    before = bits(values[:]).copy()
    assert not sample(50 * params.sample_time)
    assert np.array_equal(bits(values[:]), before)


def test_errors_are_the_pythons(monkeypatch):
    params = MODES["constrained"]
    python, compiled = ESSPCController(params, Helix()), kernels.CompiledESSPC(params, Helix())
    state = list(_states(1))
    state[7] = math.inf
    for model in (python, compiled):
        with pytest.raises(ValueError, match="math domain error"):
            model.compute(0.0, state)

    def failing(G, f, lower, upper):
        raise FloatingPointError("the constrained E-SSPC QP failed (DAQP exit flag -1)")

    monkeypatch.setattr(esspc, "bounded_qp", failing)
    for model in (python, compiled):
        with pytest.raises(FloatingPointError, match="exit flag -1"):
            model.compute(0.2, _states(2))


def test_the_qp_gets_the_pythons_problem(monkeypatch):
    """The kernel hands bounded_qp the very G, f and bounds the Python builds."""
    params = MODES["constrained enhanced"]
    calls = {"python": [], "compiled": []}
    solve = esspc.bounded_qp
    for name in calls:
        def recording(G, f, lower, upper, name=name):
            calls[name].append([bits(v).copy() for v in (G, f, lower, upper)])
            return solve(G, f, lower, upper)

        monkeypatch.setattr(esspc, "bounded_qp", recording)
        model = (ESSPCController if name == "python" else kernels.CompiledESSPC)(params,
                                                                                Helix())
        for k in range(40):
            model.compute(k * params.sample_time, _states(k))
    assert len(calls["python"]) == len(calls["compiled"]) == 80
    for a, b in zip(calls["python"], calls["compiled"]):
        assert all(np.array_equal(x, y) for x, y in zip(a, b))


def _scenarios() -> list[Path]:
    folder = REPO / "scenarios"
    return sorted([*folder.glob("*.toml"), *folder.glob("tracking/*.toml"),
                   *folder.glob("limits/*.toml")])


def _run(config, monkeypatch=None):
    """The run's table, or the message of its divergence."""
    try:
        return simulate(config, compiled=True)
    except FloatingPointError as exc:
        return str(exc)


@pytest.mark.parametrize("path", _scenarios(), ids=lambda p: str(p.relative_to(REPO)))
def test_whole_scenario_runs_with_the_compiled_esspc_are_bit_identical(path, monkeypatch):
    """Every scenario with the E-SSPC, in-process: the compiled E-SSPC against the Python one,
    everything else on the kernels in both runs (they equal the Python models,
    test_kernels.py, test_wind_kernel.py; test_kernels.py also runs the paper's and the enhanced
    mode's scenario entirely in Python against entirely compiled). A scenario that diverges
    diverges at the same instant, and its run up to then is compared too."""
    from quadcosim.paper.inprocess import closed_loop_config
    from quadcosim.paper.project import load

    config = closed_loop_config(load(path))
    compiled = _run(config)
    with monkeypatch.context() as patch:
        patch.setattr(kernels, "esspc_controller",
                      lambda params, trajectory, compiled=None: ESSPCController(params,
                                                                                trajectory))
        python = _run(config)
    if isinstance(python, str):
        assert compiled == python
        diverged = float(re.search(r"t = ([\d.]+) s", python).group(1))
        config = dataclasses.replace(config, stop_time=math.floor(diverged * 10 - 1) / 10)
        compiled = _run(config)
        with monkeypatch.context() as patch:
            patch.setattr(kernels, "esspc_controller",
                          lambda params, trajectory, compiled=None: ESSPCController(
                              params, trajectory))
            python = _run(config)
    assert_same_run(python, compiled)


def test_the_loop_uses_the_compiled_esspc_unless_python_is_asked_for(monkeypatch):
    built = []
    factory = kernels.esspc_controller

    def spy(*args, **kwargs):
        built.append(factory(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(kernels, "esspc_controller", spy)
    simulate(ClosedLoopConfig(stop_time=0.4))
    assert type(built[-1]) is kernels.CompiledESSPC
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "python")
    simulate(ClosedLoopConfig(stop_time=0.4))
    assert type(built[-1]) is ESSPCController


def test_the_factory_chooses_as_the_environment_says(monkeypatch):
    params = ESSPCParameters()
    assert type(kernels.esspc_controller(params, Helix())) is kernels.CompiledESSPC
    assert type(kernels.esspc_controller(params, Helix(), compiled=False)) is ESSPCController
    custom = type("Custom", (Hover,), {})()  # a subclass may evaluate otherwise: Python's
    assert type(kernels.esspc_controller(params, custom, compiled=True)) is ESSPCController
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "python")
    assert type(kernels.esspc_controller(params, Helix())) is ESSPCController
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "compiled")
    assert type(kernels.esspc_controller(params, Helix())) is kernels.CompiledESSPC
    monkeypatch.setattr(kernels, "library", lambda: None)
    with pytest.raises(ParameterError, match="required but unavailable"):
        kernels.esspc_controller(params, Helix())


def test_the_fmu_builds_its_model_on_the_kernels(monkeypatch):
    from quadcosim.fmus import esspc_fmu

    values = {variable.name: variable.start for variable in esspc_fmu.PARAMETERS}
    assert type(esspc_fmu.build_model(values)) is kernels.CompiledESSPC
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "python")
    assert type(esspc_fmu.build_model(values)) is ESSPCController


# ----------------------------------------------------------- the header and the ctypes mirror

_C_TYPES = {"double": ctypes.c_double, "int": ctypes.c_int, "uint64_t": ctypes.c_uint64}
#: Every C file that defines a structure the ctypes bindings mirror.
_STRUCT_SOURCES = (kernels.ESSPC_HEADER, kernels.ESSPC_HEADER.with_name("wind_kernel.h"),
                   kernels.SOURCE)


def _header_structs() -> dict[str, list[tuple[str, object]]]:
    """The fields of every ``typedef struct {…} name;`` of the kernels' C files
    (:data:`_STRUCT_SOURCES`), as (name, ctypes type) pairs: double/int/uint64_t, arrays,
    pointers and function pointers as c_void_p, and the files' own structures by name."""
    text = "\n".join(re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
                     for path in _STRUCT_SOURCES)
    structs = {}
    for body, name in re.findall(r"typedef struct\s*{(.*?)}\s*(\w+)\s*;", text, flags=re.S):
        fields = []
        for declaration in filter(None, (d.strip() for d in body.split(";"))):
            words = declaration.split(None, 1)
            base = words[0] if words[0] != "const" else declaration.split()[1]
            rest = words[1] if words[0] != "const" else declaration.split(None, 2)[2]
            for item in (i.strip() for i in rest.split(",")):
                match = re.fullmatch(r"(\*?)\s*(\w+)((?:\[\d+\])*)", item)
                assert match, item
                pointer, field, dims = match.groups()
                if pointer or base in ("qc_bounded_qp", "void"):
                    ctype = ctypes.c_void_p
                else:
                    ctype = _C_TYPES.get(base) or structs[base]
                for size in reversed(re.findall(r"\[(\d+)\]", dims)):
                    ctype = ctype * int(size)
                fields.append((field, ctype))
        structs[name] = fields
    return structs


def test_the_ctypes_mirrors_are_the_c_structures():
    """Every structure of the kernels' C files has its ctypes mirror in models/kernels.py,
    field for field (name, type, array shape, in order)."""
    header = _header_structs()
    mirrors = {"qc_trajectory": kernels.TrajectoryStruct,
               "qc_trajectory_point": kernels.TrajectoryPointStruct,
               "qc_horizon": kernels.HorizonStruct, "qc_esspc": kernels.ESSPCStruct,
               "qc_wind": kernels.WindStruct, "qc_plant": kernels.PlantStruct,
               "qc_hinf": kernels.HinfStruct}
    assert set(header) == set(mirrors)

    def shape(ctype):
        if isinstance(ctype, list):  # a header structure: its fields
            return [(n, shape(t)) for n, t in ctype]
        if hasattr(ctype, "_length_"):
            return (ctype._length_, shape(ctype._type_))
        if hasattr(ctype, "_fields_"):
            return [(n, shape(t)) for n, t in ctype._fields_]
        return ctypes.sizeof(ctype), ctype._type_

    for name, mirror in mirrors.items():
        assert [(n, shape(t)) for n, t in header[name]] == \
            [(n, shape(t)) for n, t in mirror._fields_], name
    version = re.search(r"#define QC_ESSPC_ABI_VERSION (\d+)", kernels.ESSPC_HEADER.read_text())
    assert int(version.group(1)) == kernels.ESSPC_ABI_VERSION
    lib = kernels.library()
    assert (lib.qc_esspc_size(), lib.qc_trajectory_size(), lib.qc_horizon_size()) == (
        ctypes.sizeof(kernels.ESSPCStruct), ctypes.sizeof(kernels.TrajectoryStruct),
        ctypes.sizeof(kernels.HorizonStruct))
