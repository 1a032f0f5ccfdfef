"""ESSPCController FMU: the E-SSPC path-tracking controller of ``models.esspc`` (eqs. 18–27)."""

from __future__ import annotations

import math

from ..models.esspc import ESSPCController as ESSPCModel
from ..models.kernels import CompiledESSPC, esspc_controller
from ..models.parameters import ESSPCParameters, ParameterError
from ..models.trajectories import TrajectorySpec
from .base import SampledDataSlave
from .variables import ESSPC_CALCULATED, ESSPC_INPUTS, ESSPC_OUTPUTS, ESSPC_PARAMETERS

# The tables of fmus/variables.py under the names the adapters and tests use
INPUTS, OUTPUTS = ESSPC_INPUTS, ESSPC_OUTPUTS
PARAMETERS, CALCULATED = ESSPC_PARAMETERS, ESSPC_CALCULATED


def build_model(values) -> ESSPCModel:
    """The E-SSPC model of this FMU from the values of its parameters (on the C kernels when
    they are there, :func:`quadcosim.models.kernels.esspc_controller`).

    Parameters
    ----------
    values : mapping
        FMU parameter name → value, for every parameter of :data:`PARAMETERS`. With
        ``trajectory = "waypoints"`` the CSV named by ``waypoints_file`` is read (absolute, or
        relative to the working directory): the only input that is not in ``values``.

    Raises
    ------
    ParameterError
        A value out of range or an unreadable way-point file, naming the parameter.
    """
    v = values.__getitem__
    params = ESSPCParameters(
        sample_time=v("sample_time"), N2_z=v("N2_z"), Nu_z=v("Nu_z"), Qz=(v("Qz_1"), v("Qz_2")),
        Rz=v("Rz"), N2_xy=v("N2_xy"), Nu_xy=v("Nu_xy"),
        Qxy=tuple(v(f"Qxy_{i}") for i in range(1, 5)), Rxy=(v("Rxy_1"), v("Rxy_2")), m=v("m"),
        g=v("g"), max_tilt=v("max_tilt"), constrained=bool(v("constrained")),
        U1_min=v("U1_min"), U1_max=v("U1_max"), feedforward_lead=v("feedforward_lead"),
        disturbance_observer=bool(v("disturbance_observer")),
        observer_time_constant=v("observer_time_constant"))
    csv, source = "", "waypoints_file"
    if v("trajectory") == "waypoints":
        source = v("waypoints_file")
        if not source:
            raise ParameterError("parameter 'waypoints_file' must name a CSV file when "
                                 "trajectory = waypoints")
        try:
            with open(source, encoding="utf-8") as f:
                csv = f.read()
        except OSError as exc:
            raise ParameterError(f"parameter 'waypoints_file': cannot read {source}: "
                                 f"{exc.strerror}") from None
    spec = TrajectorySpec(kind=v("trajectory"), center_x=v("traj_center_x"),
                          center_y=v("traj_center_y"), z0=v("traj_z0"), radius=v("traj_radius"),
                          omega=v("traj_omega"), climb_rate=v("traj_climb_rate"),
                          yaw=v("traj_yaw"), waypoints_csv=csv, source=source)
    return esspc_controller(params, spec.build())


class ESSPCController(SampledDataSlave):
    """E-SSPC path-tracking MPC (eqs. 18-27) as a sampled-data controller.

    At each sample instant it reads the 12 measured states and outputs the thrust and the
    attitude references, held until the next instant.
    """

    description = ("Error-model state-space predictive controller (E-SSPC) of Raffo, Ortega and "
                   "Rubio (IFAC 2008), eqs. 18-27: thrust and roll/pitch/yaw references from the "
                   "measured state and a reference trajectory; sampled-data, outputs held "
                   "between samples.")
    VARIABLES = INPUTS + OUTPUTS + PARAMETERS + CALCULATED

    def _setup(self) -> None:
        self._setup_sampling()
        self.model = build_model(self.parameter_values())
        self._in = self.vr("x")
        self._out = self.vr("U1")
        self._advance = (self.model.io_sampler(self._reals, self._in, self._out)
                         if isinstance(self.model, CompiledESSPC) else self._python_sample)

    def _compute_calculated_parameters(self) -> None:
        self.set_value("prediction_time_z", self.value("N2_z") * self.sample_time)
        self.set_value("prediction_time_xy", self.value("N2_xy") * self.sample_time)

    def _python_sample(self, t: float) -> bool:
        out = self.model.compute(t, self._reals[self._in:self._in + 12])
        values = (out.U1, out.phi_ref, out.theta_ref, out.psi_ref, out.x_ref, out.y_ref,
                  out.z_ref, out.U1_ref, out.ux, out.uy)
        if not all(map(math.isfinite, values)):
            return False
        self._reals[self._out:self._out + 10] = values
        return True

    def _sample(self, t: float) -> None:
        if not self._advance(t):
            self._error("the E-SSPC produced a non-finite command")
