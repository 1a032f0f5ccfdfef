"""ESSPCController FMU: the E-SSPC path-tracking controller of ``models.esspc`` (eqs. 18–27)."""

from __future__ import annotations

import math

from ..models.esspc import ESSPCController as ESSPCModel
from ..models.kernels import CompiledESSPC, esspc_controller
from ..models.parameters import ESSPCParameters, ParameterError
from ..models.trajectories import TRAJECTORY_KINDS, TrajectorySpec
from .base import SampledDataSlave, Variable, held_outputs, real_inputs
from .plant_fmu import STATE

_E = ESSPCParameters()
_S = TrajectorySpec()

INPUTS = real_inputs(((n, u, f"Measured {d[0].lower()}{d[1:]}") for n, u, d in STATE),
                     start=0.0)
_OUT = (("U1", "N", "Thrust command"),
        ("phi_ref", "rad", "Roll reference for the attitude loop (eq. 19 inverted)"),
        ("theta_ref", "rad", "Pitch reference for the attitude loop"),
        ("psi_ref", "rad", "Yaw reference (from the trajectory)"),
        ("x_ref", "m", "x of the virtual reference vehicle at the last sample"),
        ("y_ref", "m", "y of the virtual reference vehicle at the last sample"),
        ("z_ref", "m", "z of the virtual reference vehicle at the last sample"),
        ("U1_ref", "N", "Thrust of the virtual reference vehicle"),
        ("ux", "1", "Applied virtual input u_x (eq. 19)"),
        ("uy", "1", "Applied virtual input u_y (eq. 19)"))
OUTPUTS = held_outputs(_OUT)
PARAMETERS = (
    Variable("sample_time", "parameter", "fixed",
             "Sample time T of the predictive controller (any communication step dividing it "
             "works)", _E.sample_time, "s"),
    Variable("N2_z", "parameter", "fixed",
             "Prediction horizon of the height controller (1 to 200 samples)", _E.N2_z,
             type="Integer"),
    Variable("Nu_z", "parameter", "fixed",
             "Control horizon of the height controller (1 to N2_z samples)", _E.Nu_z,
             type="Integer"),
    Variable("Qz_1", "parameter", "fixed", "Weight of the height error", _E.Qz[0], "1"),
    Variable("Qz_2", "parameter", "fixed", "Weight of the vertical velocity error", _E.Qz[1], "1"),
    Variable("Rz", "parameter", "fixed", "Weight of the thrust error", _E.Rz, "1"),
    Variable("N2_xy", "parameter", "fixed",
             "Prediction horizon of the x-y controller (1 to 200 samples)", _E.N2_xy,
             type="Integer"),
    Variable("Nu_xy", "parameter", "fixed",
             "Control horizon of the x-y controller (1 to N2_xy samples)", _E.Nu_xy,
             type="Integer"),
    *(Variable(f"Qxy_{i + 1}", "parameter", "fixed", f"Weight of the {what} error", _E.Qxy[i],
               "1") for i, what in enumerate(("x", "x velocity", "y", "y velocity"))),
    Variable("Rxy_1", "parameter", "fixed", "Weight of the u_x error", _E.Rxy[0], "1"),
    Variable("Rxy_2", "parameter", "fixed", "Weight of the u_y error", _E.Rxy[1], "1"),
    Variable("m", "parameter", "fixed", "Nominal mass used by the controller", _E.m, "kg"),
    Variable("g", "parameter", "fixed", "Nominal gravity used by the controller", _E.g, "m/s2"),
    Variable("max_tilt", "parameter", "fixed",
             "Largest roll/pitch reference; in constrained mode |u_x|, |u_y| <= sin(max_tilt)",
             _E.max_tilt, "rad"),
    Variable("constrained", "parameter", "fixed",
             "Solve the E-SSPC with thrust and tilt bounds as a QP (needs the daqp package)",
             _E.constrained, type="Boolean"),
    Variable("U1_min", "parameter", "fixed", "Lower thrust bound (constrained mode)", _E.U1_min,
             "N"),
    Variable("U1_max", "parameter", "fixed", "Upper thrust bound (constrained mode)", _E.U1_max,
             "N"),
    Variable("feedforward_lead", "parameter", "fixed",
             "Enhanced mode: take the horizontal feed-forward this far ahead, to cancel the "
             "delay 2 zeta_f/omega_f of the attitude loop's reference filter (0 = the paper's "
             "law)", _E.feedforward_lead, "s"),
    Variable("disturbance_observer", "parameter", "fixed",
             "Enhanced mode: estimate the unmeasured acceleration (wind, mass error) from the "
             "velocity change and the held thrust, and cancel it (off = the paper's law)",
             _E.disturbance_observer, type="Boolean"),
    Variable("observer_time_constant", "parameter", "fixed",
             "Time constant of the disturbance observer's low-pass", _E.observer_time_constant,
             "s"),
    Variable("trajectory", "parameter", "fixed",
             "Reference kind: " + ", ".join(TRAJECTORY_KINDS), _S.kind, type="String"),
    Variable("traj_center_x", "parameter", "fixed",
             "Centre x of helix/circle/figure-eight, set-point x of hover", _S.center_x, "m"),
    Variable("traj_center_y", "parameter", "fixed",
             "Centre y of helix/circle/figure-eight, set-point y of hover", _S.center_y, "m"),
    Variable("traj_z0", "parameter", "fixed", "Start height of the helix, height of the others",
             _S.z0, "m"),
    Variable("traj_radius", "parameter", "fixed",
             "Radius of helix/circle, amplitude of the figure-eight", _S.radius, "m"),
    Variable("traj_omega", "parameter", "fixed", "Angular rate along the path", _S.omega,
             "rad/s"),
    Variable("traj_climb_rate", "parameter", "fixed", "Vertical speed of the helix",
             _S.climb_rate, "m/s"),
    Variable("traj_yaw", "parameter", "fixed", "Yaw reference", _S.yaw, "rad"),
    Variable("waypoints_file", "parameter", "fixed",
             "CSV file t,x,y,z[,yaw] for trajectory = waypoints (absolute, or relative to the "
             "working directory; quadcosim scenarios give it relative to the scenario file)",
             "", type="String"),
)
CALCULATED = (
    Variable("prediction_time_z", "calculatedParameter", "fixed",
             "Time covered by the height prediction, N2_z * sample_time", unit="s",
             depends_on=("N2_z", "sample_time")),
    Variable("prediction_time_xy", "calculatedParameter", "fixed",
             "Time covered by the x-y prediction, N2_xy * sample_time", unit="s",
             depends_on=("N2_xy", "sample_time")),
)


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
