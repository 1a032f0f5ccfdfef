"""The C kernels (models/native/quadrotor_kernels.c) give the Python models' bits: step by step
on varied inputs, over the paper's and the enhanced mode's whole in-process runs (every
column), in the rotor mode with a fault and with torque limits; and they are really there."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from quadcosim.fmus import build
from quadcosim.models import kernels
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.hinf import HinfAttitudeController
from quadcosim.models.parameters import (
    DisturbanceStep,
    HinfParameters,
    InitialState,
    ParameterError,
    QuadrotorParameters,
    RotorLimits,
    enhanced_esspc_parameters,
    paper_disturbances,
)
from quadcosim.models.plant import QuadrotorPlant, RotorMixer
from quadcosim.models.trajectories import FigureEight

from ..conftest import assert_same_run

REPO = Path(__file__).resolve().parents[2]


def test_the_library_is_built_and_loaded():
    """A test that cannot run the kernels fails: pip install builds them."""
    assert kernels.library() is not None, kernels.status()
    assert kernels.use_compiled(None)
    assert kernels.use_compiled(True)


def test_pip_and_the_fmu_build_compile_with_the_same_flags():
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    ext = {e["name"]: e for e in pyproject["tool"]["setuptools"]["ext-modules"]}
    kernel = ext["quadcosim.models._kernels"]
    assert kernel["sources"] == [f"models/native/{name}" for name in build.KERNEL_SOURCES]
    assert tuple(kernel["extra-compile-args"]) == kernels.COMPILE_FLAGS
    assert {"-ffp-contract=off", "-fno-builtin-sin", "-fno-builtin-cos"} <= set(
        kernels.COMPILE_FLAGS) and "-ffast-math" not in kernels.COMPILE_FLAGS


def _inputs(k: int):
    """Varied commands: large enough to saturate rotors, signs of every kind."""
    return (7.3 + 3.0 * math.sin(0.013 * k),
            (0.4 * math.sin(0.07 * k), -0.3 * math.cos(0.05 * k), 0.05 * math.sin(0.11 * k)),
            (0.2 * math.cos(0.03 * k), -0.1, 0.3 * math.sin(0.02 * k)),
            (0.01 * math.sin(0.09 * k), 0.0, -0.02))


@pytest.mark.parametrize("limits", [None, RotorLimits()])
@pytest.mark.parametrize("h", [1e-3, 2.5e-3])
def test_plant_step_is_bit_identical(limits, h):
    args = (QuadrotorParameters(Ixx=0.0045), InitialState(phi=0.1, dpsi=0.2), 1e-3, limits,
            (1.0, 0.8, 1.0, 0.6))
    python, compiled = QuadrotorPlant(*args), kernels.CompiledPlant(*args)
    for k in range(2000):
        assert python.step(h, *_inputs(k)) == compiled.step(h, *_inputs(k))
        if k == 700 and limits is not None:  # a rotor fault, as the FMU applies it
            for plant in (python, compiled):
                plant.mixer = RotorMixer(0.21, limits, (1.0, 0.0, 1.0, 1.0))
    assert python.state == compiled.state and python.time == compiled.time
    assert python.last_allocation == compiled.last_allocation
    assert (limits is None) == (compiled.last_allocation is None)
    assert python.energy() == compiled.energy()


@pytest.mark.parametrize("params", [
    HinfParameters(),
    HinfParameters(Ixx=0.005, wu=0.5, ref_filter_omega=15.0, ref_filter_zeta=0.8),
    HinfParameters(torque_limits=True, tau_max=(0.05, 0.05, 0.01)),
    HinfParameters(torque_limits=True, anti_windup=True, tau_max=(0.05, 0.05, 0.01)),
])
def test_hinf_law_is_bit_identical_with_and_without_saturation(params):
    python, compiled = (HinfAttitudeController(params, 2e-3),
                        kernels.CompiledHinf(params, 2e-3))
    for k in range(2000):
        ref = (0.3 * math.sin(0.01 * k), -0.2, 1.0 + 0.5 * math.cos(0.02 * k))
        eta = (0.1 * math.sin(0.03 * k), 0.05 * math.cos(0.017 * k), 0.9)
        deta = (0.4 * math.cos(0.03 * k), -0.3 * math.sin(0.05 * k), 0.1)
        assert python.compute(ref, eta, deta) == compiled.compute(ref, eta, deta)
        assert python.get_state() == compiled.get_state()
    saved = compiled.get_state()
    compiled.reset()
    assert compiled.get_state() == HinfAttitudeController(params, 2e-3).get_state()
    compiled.set_state(saved)
    assert compiled.get_state() == python.get_state()


@pytest.mark.parametrize("case", ["paper", "enhanced"])
def test_whole_in_process_runs_are_bit_identical(case):
    config = ClosedLoopConfig() if case == "paper" else \
        ClosedLoopConfig(esspc=enhanced_esspc_parameters())
    assert_same_run(simulate(config, compiled=False), simulate(config, compiled=True))


def test_rotor_mode_with_a_fault_and_torque_limits_off_the_grid_is_bit_identical():
    """Events between grid points, at the start and at the stop time, a rotor fault, the
    saturated law: the C loop's segments start exactly where the Python loop applies them."""
    events = (DisturbanceStep(0.0, "dist_tau_psi", 0.05),
              DisturbanceStep(0.0105, "dist_fx", 0.1),
              DisturbanceStep(1.23456, "rotor_efficiency_3", 0.7),
              DisturbanceStep(1.23456, "dist_tau_phi", 0.02),
              DisturbanceStep(3.0, "dist_fz", -0.5))
    config = ClosedLoopConfig(
        rotor_limits=RotorLimits(), disturbances=events, stop_time=3.0,
        trajectory=FigureEight(amplitude=1.0, omega=0.5, z=1.0),
        hinf=HinfParameters(torque_limits=True, anti_windup=True))
    python, compiled = simulate(config, compiled=False), simulate(config, compiled=True)
    assert_same_run(python, compiled)
    assert compiled["plant.dist_fz"][-1] == -0.5 and compiled["plant.dist_fx"][10] == 0.0
    assert compiled["plant.dist_fx"][11] == 0.1


def test_the_paper_disturbances_change_the_run():
    """The comparison above is not between two runs that ignore the loop's inputs."""
    quiet = simulate(ClosedLoopConfig(disturbances=(), stop_time=6.0), compiled=True)
    steps = simulate(ClosedLoopConfig(disturbances=paper_disturbances(), stop_time=6.0),
                     compiled=True)
    assert np.abs(quiet["plant.psi"] - steps["plant.psi"]).max() > 1e-4


def test_environment_variable_chooses_the_implementation(monkeypatch):
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "python")
    assert type(kernels.quadrotor_plant()) is QuadrotorPlant
    assert type(kernels.hinf_controller(HinfParameters(), 1e-3)) is HinfAttitudeController
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "compiled")
    assert type(kernels.quadrotor_plant()) is kernels.CompiledPlant
    monkeypatch.setenv(kernels.ENVIRONMENT_VARIABLE, "fast")
    with pytest.raises(ParameterError, match="QUADCOSIM_KERNELS must be"):
        kernels.use_compiled()
    monkeypatch.delenv(kernels.ENVIRONMENT_VARIABLE)
    assert type(kernels.quadrotor_plant(compiled=False)) is QuadrotorPlant


def test_without_the_library_python_runs_and_required_kernels_are_an_error(monkeypatch):
    monkeypatch.setattr(kernels, "library", lambda: None)
    monkeypatch.setattr(kernels, "status", lambda: "missing for the test")
    assert not kernels.use_compiled(None)
    assert type(kernels.quadrotor_plant()) is QuadrotorPlant
    with pytest.raises(ParameterError, match="required but unavailable: missing for the test"):
        kernels.use_compiled(True)


def test_an_unusual_step_raises_as_the_python_plant_does():
    for plant in (QuadrotorPlant(), kernels.CompiledPlant()):
        with pytest.raises(ValueError, match="cannot convert float NaN to integer"):
            plant.step(math.nan, 7.0, (0.0, 0.0, 0.0))
        assert plant.state == InitialState().as_tuple()
    huge = 1e306  # h / internal_step overflows to inf: no number of sub-steps
    for plant in (QuadrotorPlant(), kernels.CompiledPlant()):
        with pytest.raises(OverflowError):
            plant.step(huge, 7.0, (0.0, 0.0, 0.0))
        assert plant.state == InitialState().as_tuple()
