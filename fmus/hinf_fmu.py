"""HinfAttitudeController FMU: the nonlinear H∞ attitude controller of ``models.hinf``."""

from __future__ import annotations

from ..models.hinf import HinfAttitudeController as HinfModel
from ..models.kernels import hinf_controller
from ..models.parameters import HinfParameters
from .base import SampledDataSlave
from .variables import HINF, HINF_CALCULATED, HINF_INPUTS, HINF_OUTPUTS, HINF_PARAMETERS

# The tables of fmus/variables.py under the names the adapters and tests use
INPUTS, OUTPUTS = HINF_INPUTS, HINF_OUTPUTS
PARAMETERS, CALCULATED = HINF_PARAMETERS, HINF_CALCULATED


def build_model(values) -> HinfModel:
    """The H∞ controller model of this FMU from the values of its parameters (on the C kernels
    when they are there, :func:`quadcosim.models.kernels.use_compiled`).

    Parameters
    ----------
    values : mapping
        FMU parameter name → value, for every parameter of :data:`PARAMETERS`.

    Raises
    ------
    ParameterError
        A value out of range, naming the parameter.
    """
    v = values.__getitem__
    params = HinfParameters(
        w1=v("w1"), w2=v("w2"), w3=v("w3"), wu=v("wu"), Ixx=v("Ixx"), Iyy=v("Iyy"),
        Izz=v("Izz"), ref_filter_omega=v("ref_filter_omega"),
        ref_filter_zeta=v("ref_filter_zeta"), torque_limits=bool(v("torque_limits")),
        tau_max=(v("tau_max_phi"), v("tau_max_theta"), v("tau_max_psi")),
        anti_windup=bool(v("anti_windup")))
    return hinf_controller(params, v("sample_time"))


class HinfAttitudeController(SampledDataSlave):
    """Nonlinear H-infinity attitude controller (eqs. 34-41) as a sampled-data controller."""

    description = HINF.description
    VARIABLES = HINF.variables

    def _setup(self) -> None:
        self._setup_sampling()
        self.model = build_model(self.parameter_values())
        self._advance = self.model.io_stepper(self._reals, self.vr("phi_ref"), self.vr("tau_phi"))

    def _compute_calculated_parameters(self) -> None:
        self.set_value("kd", self.model.params.kd)
        self.set_value("ki", self.model.params.ki)

    def _sample(self, t: float) -> None:
        if not self._advance():
            self._error(f"the attitude controller produced a non-finite moment at t = {t} s")
