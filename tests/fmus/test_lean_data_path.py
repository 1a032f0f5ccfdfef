"""The lean FMI data path: the kernels inside the FMUs give the pure-Python bits over whole
co-simulated runs, and the status shim serves fmi2GetReal/fmi2SetReal of Real variables from the
slave's own array (one store), leaving everything unusual to the slave's checks."""

from __future__ import annotations

import gc
import math
import weakref

import pytest
from fmpy.fmi1 import FMICallException

from quadcosim.fmus.base import SHARED_VALUES_VR
from quadcosim.models.kernels import ENVIRONMENT_VARIABLE
from quadcosim.models.parameters import STATE_NAMES

from ..conftest import SCENARIOS, assert_same_run, simulate

STATE = list(STATE_NAMES)  # the plant's outputs, in their order


@pytest.mark.parametrize("scenario", ["paper.toml", "enhanced.toml"])
def test_cosimulated_runs_with_the_kernels_equal_the_pure_python_fmus(
        project_fmus, monkeypatch, scenario):
    """Every column of the whole run, bit for bit; ``compiled`` makes an FMU fail if it could
    not load its kernels, so the second run really is on them."""
    runs = {}
    for choice in ("python", "compiled"):
        monkeypatch.setenv(ENVIRONMENT_VARIABLE, choice)
        runs[choice] = simulate(SCENARIOS / scenario)
        assert runs[choice].complete
    python, compiled = runs["python"], runs["compiled"]
    assert len(python.columns) > 40
    assert_same_run(python, compiled)
    assert python.summary["metrics"] == compiled.summary["metrics"]


def _slave(instance_name: str, fmu: str = "QuadrotorPlant"):
    """The Python slave object behind an FMU instance of this process (FMPy host)."""
    found = [o for o in gc.get_objects() if type(o).__name__ == fmu
             and "_shared_offered" in vars(o) and vars(o).get("instance_name") == instance_name]
    assert len(found) == 1, found
    return found[0]


def _count_calls(slave, method: str) -> list:
    calls = []
    original = getattr(slave, method)

    def counted(*args):
        calls.append(args)
        return original(*args)

    setattr(slave, method, counted)  # pythonfmu looks the method up on the instance
    return calls


def test_the_shim_serves_real_values_from_the_slaves_array(Instance, fmus):
    inst = Instance(fmus["QuadrotorPlant"], "shared-plant")
    slave = _slave("shared-plant")
    assert slave._shared_offered  # the shim asked, right after instantiation
    sets, gets = _count_calls(slave, "set_real"), _count_calls(slave, "get_real")
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    assert inst.get("z", "hover_thrust") == [0.5, pytest.approx(0.74 * 9.81)]
    assert len(gets) == 1  # in initialisation mode calculated values come from the slave
    inst.fmu.exitInitializationMode()
    inst.fmu.setReal([inst.vr["U1"], inst.vr["tau_phi"]], [7.5, 1e-3])
    assert sets == []  # finite values of Real inputs: stored by the shim, in the one store
    assert slave._reals[inst.vr["U1"]] == 7.5 and slave.value("tau_phi") == 1e-3
    inst.fmu.doStep(0.0, 1e-3)
    z, vz = inst.get("z", "vz")
    assert gets == [gets[0]] and (z, vz) == (slave.value("z"), slave.value("vz"))
    assert vz == pytest.approx((7.5 / 0.74 - 9.81) * 1e-3, rel=1e-9)
    # everything unusual is the slave's: the same checks and messages as without the shim
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.setReal([inst.vr["U1"], inst.vr["tau_theta"]], [7.0, math.inf])
    assert len(sets) == 1 and inst.errors() == ["input 'tau_theta' must be finite, got inf"]
    assert slave.value("U1") == 7.0  # the slave stored the valid value before the bad one


@pytest.mark.parametrize("what,call,message", [
    ("a parameter", lambda i: i.fmu.setReal([i.vr["m"]], [1.0]),
     "parameter 'm' is fixed and cannot be changed after initialisation"),
    ("an output", lambda i: i.fmu.setReal([i.vr["x"]], [1.0]), "output 'x' cannot be set"),
    ("a Boolean as a Real", lambda i: i.fmu.getReal([i.vr["rotor_mode"]]),
     "are not Real variables"),
    ("the reserved reference", lambda i: i.fmu.getString([SHARED_VALUES_VR]),
     f"value references [{SHARED_VALUES_VR}] are not String variables"),
])
def test_what_the_shim_does_not_serve_is_checked_by_the_slave(Instance, fmus, what, call,
                                                                message):
    inst = Instance(fmus["QuadrotorPlant"]).init()
    with pytest.raises(FMICallException, match="status 3"):
        call(inst)
    assert len(inst.errors()) == 1 and message in inst.errors()[0], what
    inst.free()


def test_reset_shares_the_values_of_the_new_slave(Instance, fmus):
    def run(inst):
        out = []
        for k in range(50):
            inst.fmu.setReal([inst.vr["U1"], inst.vr["tau_psi"]], [7.4, 1e-4 * k])
            inst.fmu.doStep(k * 1e-3, 1e-3)
            out.append(inst.get(*STATE))
        return out

    inst = Instance(fmus["QuadrotorPlant"], "reset-plant").init(psi0=0.2)
    first = run(inst)
    old = weakref.ref(_slave("reset-plant"))
    inst.fmu.reset()
    gc.collect()
    new = _slave("reset-plant")
    assert old() is None and new._shared_offered  # the old slave and its array are gone
    # the start values again (outputs 0 until initialisation), served from the new array
    assert inst.get("psi", "U1", "psi0") == [0.0, 0.0, 0.5]
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.set(psi0=0.2)
    inst.fmu.exitInitializationMode()
    assert run(inst) == first
    inst.free()
