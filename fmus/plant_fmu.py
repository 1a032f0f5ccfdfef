"""QuadrotorPlant FMU: the Lagrange–Euler quadrotor of ``models.plant`` (paper eqs. 1–17)."""

from __future__ import annotations

from ..models.kernels import quadrotor_plant
from ..models.parameters import (
    ROTOR_EFFICIENCY_CHANNELS,
    InitialState,
    QuadrotorParameters,
    RotorLimits,
)
from ..models.plant import QuadrotorPlant as PlantModel
from .base import QuadcosimSlave
from .variables import (
    PLANT,
    PLANT_CALCULATED,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    PLANT_PARAMETERS,
    PLANT_ROTOR_OUTPUTS,
    PLANT_STATE,
)

# The tables of fmus/variables.py under the names the adapters and tests use
INPUTS, STATE = PLANT_INPUTS, PLANT_STATE
OUTPUTS, ROTOR_OUTPUTS = PLANT_OUTPUTS, PLANT_ROTOR_OUTPUTS
PARAMETERS, CALCULATED = PLANT_PARAMETERS, PLANT_CALCULATED


def _efficiency(value) -> tuple[float, float, float, float]:
    return tuple(value(name) for name in ROTOR_EFFICIENCY_CHANNELS)


def build_model(values) -> PlantModel:
    """The plant model of this FMU from the values of its parameters (on the C kernels when
    they are there, :func:`quadcosim.models.kernels.use_compiled`).

    Parameters
    ----------
    values : mapping
        FMU parameter name → value, for every parameter of :data:`PARAMETERS` (the FMU's
        start values where a scenario sets none). No FMI involved: an in-process runner can
        build the same model from a scenario's parameters.

    Raises
    ------
    ParameterError
        A value out of range, naming the parameter.
    """
    v = values.__getitem__
    params = QuadrotorParameters(m=v("m"), g=v("g"), l=v("l"), Ixx=v("Ixx"), Iyy=v("Iyy"),
                                 Izz=v("Izz"))
    init = InitialState(**{n: v(n + "0") for n, _, _ in STATE})
    limits = (RotorLimits(thrust_min=v("thrust_min"), thrust_max=v("thrust_max"),
                          yaw_coefficient=v("yaw_coefficient")) if v("rotor_mode") else None)
    return quadrotor_plant(params, init, v("internal_step"), limits, _efficiency(v))


class QuadrotorPlant(QuadcosimSlave):
    """Quadrotor plant (Raffo, Ortega, Rubio, IFAC 2008, eqs. 1-17) integrated with RK4.

    doStep(t, h) integrates over [t, t + h] with the inputs held. Outputs are the state.
    """

    description = PLANT.description
    VARIABLES = PLANT.variables

    def _setup(self) -> None:
        self.model = build_model(self.parameter_values())
        self._out = self.vr("x")
        self._rotor_out = self.vr("rotor_thrust_1")
        self._advance = self.model.io_stepper(self._reals, self.vr("U1"), self._out,
                                              self._rotor_out)

    def _tunable_changed(self, name: str) -> None:
        if self.model.mixer is not None:
            self.model.set_rotor_efficiency(_efficiency(self.value))

    def _compute_calculated_parameters(self) -> None:
        self.set_value("hover_thrust", self.model.params.m * self.model.params.g)

    def _initial_outputs(self) -> None:
        self._reals[self._out:self._out + 12] = self.model.state
        self._reals[self._rotor_out:self._rotor_out + 4] = (0.0, 0.0, 0.0, 0.0)

    def _step(self, t: float, h: float) -> None:
        if not self._advance(h):
            self._error(f"the plant state became non-finite at t = {t + h} s")

    def _model_state(self):
        return {"state": list(self.model.state), "time": self.model.time}

    def _restore_model_state(self, state) -> None:
        self.model.state = tuple(state["state"])
        self.model.time = state["time"]
