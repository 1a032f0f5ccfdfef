"""Plant integration: energy, equilibrium, convergence order, rotor-level mode."""

import math

import numpy as np
import pytest

from quadcosim.models.parameters import (
    InitialState,
    ParameterError,
    QuadrotorParameters,
    RotorLimits,
)
from quadcosim.models.plant import MIN_INTERNAL_STEP, QuadrotorPlant, RotorMixer


def spinning_state():
    return InitialState(x=0.1, vx=0.3, vy=-0.2, vz=0.1, phi=0.3, theta=-0.2, psi=0.4,
                        dphi=2.0, dtheta=-1.5, dpsi=3.0)


def test_free_plant_conserves_energy_over_10s():
    params = QuadrotorParameters(g=0.0, Ixx=0.004, Iyy=0.0047, Izz=0.0084)
    plant = QuadrotorPlant(params, spinning_state(), internal_step=1e-3)
    e0 = plant.energy()
    drift = 0.0
    for _ in range(10000):
        plant.step(1e-3, 0.0, (0.0, 0.0, 0.0))
        drift = max(drift, abs(plant.energy() - e0))
    assert drift / e0 < 1e-8


def test_energy_with_gravity_is_conserved_in_free_fall():
    plant = QuadrotorPlant(QuadrotorParameters(), spinning_state())
    e0 = plant.energy()
    for _ in range(2000):
        plant.step(1e-3, 0.0, (0.0, 0.0, 0.0))
    assert abs(plant.energy() - e0) / abs(e0) < 1e-9
    assert plant.state[2] == pytest.approx(0.5 + 0.1 * 2 - 0.5 * 9.81 * 4, abs=1e-9)


def test_hover_equilibrium_holds():
    p = QuadrotorParameters()
    init = InitialState(x=1.0, y=-2.0, z=3.0, psi=0.7)
    plant = QuadrotorPlant(p, init)
    for _ in range(10000):
        plant.step(1e-3, p.m * p.g, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(plant.state, init.as_tuple(), atol=1e-12)


def test_rk4_is_fourth_order():
    def final(h):
        plant = QuadrotorPlant(QuadrotorParameters(g=0.0), spinning_state(), internal_step=h)
        plant.step(0.5, 1.0, (0.001, -0.002, 0.003))
        return np.array(plant.state)

    reference = final(1e-4)
    e1 = np.abs(final(4e-3) - reference).max()
    e2 = np.abs(final(2e-3) - reference).max()
    assert 12 < e1 / e2 < 20


def test_step_uses_ceil_substeps():
    a = QuadrotorPlant(internal_step=1e-3, initial_state=spinning_state())
    b = QuadrotorPlant(internal_step=0.4e-3, initial_state=spinning_state())  # 3 sub-steps
    c = QuadrotorPlant(internal_step=1e-3 / 3, initial_state=spinning_state())
    for plant in (a, b, c):
        plant.step(1e-3, 7.0, (0.01, 0.0, 0.0))
    assert b.state == c.state
    assert b.state != a.state


def rotor_vs_direct(h):
    """Final-state difference between rotor mode (no saturation) and direct mode at step h."""
    limits = RotorLimits(thrust_min=0.0, thrust_max=100.0)
    gentle = InitialState(phi=0.2, theta=-0.1, dphi=0.1, dtheta=-0.2, dpsi=0.1)
    direct = QuadrotorPlant(initial_state=gentle)
    rotor = QuadrotorPlant(initial_state=gentle, rotor_limits=limits)
    for k in range(round(0.5 / h)):
        tau = (0.002 * math.sin(k * h / 0.05), -0.001, 0.0005)
        phi, theta = rotor.state[6], rotor.state[7]
        rotor.step(h, 7.5, tau)
        direct.step(h, 7.5, tau)
        # the allocated body moment maps back to the commanded τ_η at the step start
        tx, ty, tz = rotor.last_allocation.body_torque
        sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        back = (tx, cp * ty - sp * tz, -st * tx + sp * ct * ty + cp * ct * tz)
        np.testing.assert_allclose(back, tau, atol=1e-15)
        assert not rotor.last_allocation.saturated
    return np.abs(np.array(rotor.state) - np.array(direct.state)).max()


def test_rotor_mode_without_saturation_equals_direct_mode():
    # The rotor mode holds the body moment over a step, the direct mode the generalised one;
    # they differ only by that hold, an O(h) effect that halves with the step.
    d1, d2 = rotor_vs_direct(1e-3), rotor_vs_direct(0.5e-3)
    assert d1 < 1e-5
    assert 0.4 < d2 / d1 < 0.6


def test_mixer_round_trip_saturation_and_lost_rotor():
    mixer = RotorMixer(0.21, RotorLimits(0.0, 4.0, 0.016))
    alloc = mixer.allocate(7.0, 0.01, -0.02, 0.003)
    assert alloc.U1 == pytest.approx(7.0)
    np.testing.assert_allclose(alloc.body_torque, (0.01, -0.02, 0.003), atol=1e-15)
    assert not alloc.saturated
    big = mixer.allocate(7.0, 1.0, 0.0, 0.0)  # 1 N·m of roll needs a 2.4 N thrust difference
    assert big.saturated and max(big.thrusts) <= 4.0 and min(big.thrusts) >= 0.0
    broken = RotorMixer(0.21, RotorLimits(), efficiency=(1.0, 0.0, 1.0, 1.0))
    assert broken.allocate(7.0, 0.0, 0.0, 0.0).thrusts[1] == 0.0


@pytest.mark.parametrize("field,value", [("m", -1.0), ("Ixx", 0.0), ("g", math.nan)])
def test_bad_parameters_are_named(field, value):
    with pytest.raises(ParameterError, match=f"'{field}'"):
        QuadrotorPlant(QuadrotorParameters(**{field: value}))


@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan, math.inf, 0.999e-6, 1e-300])
def test_bad_internal_step(step):
    # below a microsecond a run would take years of sub-steps: refused, with the bound named
    with pytest.raises(ParameterError, match=r"'internal_step' must be a finite number >= 1e-06"):
        QuadrotorPlant(internal_step=step)


def test_smallest_internal_step_is_accepted():
    plant = QuadrotorPlant(internal_step=MIN_INTERNAL_STEP)
    plant.step(1e-5, 0.74 * 9.81, (0.0, 0.0, 0.0))  # 10 sub-steps
    assert math.isfinite(plant.state[2])
