"""HinfAttitudeController FMU: the nonlinear H∞ attitude controller of ``models.hinf``."""

from __future__ import annotations

from ..models.hinf import HinfAttitudeController as HinfModel
from ..models.kernels import hinf_controller
from ..models.parameters import HinfParameters
from .base import SampledDataSlave, Variable, held_outputs, real_inputs

_H = HinfParameters()

INPUTS = real_inputs((
    ("phi_ref", "rad", "Roll reference (held between E-SSPC samples)"),
    ("theta_ref", "rad", "Pitch reference"),
    ("psi_ref", "rad", "Yaw reference"),
    ("phi", "rad", "Measured roll angle"),
    ("theta", "rad", "Measured pitch angle"),
    ("psi", "rad", "Measured yaw angle"),
    ("dphi", "rad/s", "Measured roll angle rate"),
    ("dtheta", "rad/s", "Measured pitch angle rate"),
    ("dpsi", "rad/s", "Measured yaw angle rate"),
))
_OUT = (("tau_phi", "N.m", "Roll moment command (eq. 40, sign-corrected)"),
        ("tau_theta", "N.m", "Pitch moment command"),
        ("tau_psi", "N.m", "Yaw moment command"),
        ("phi_d", "rad", "Filtered roll reference eta_d tracked by the law"),
        ("theta_d", "rad", "Filtered pitch reference"),
        ("psi_d", "rad", "Filtered yaw reference"),
        ("int_e_phi", "rad.s", "Integral of the roll error"),
        ("int_e_theta", "rad.s", "Integral of the pitch error"),
        ("int_e_psi", "rad.s", "Integral of the yaw error"))
OUTPUTS = held_outputs(_OUT)
PARAMETERS = (
    Variable("sample_time", "parameter", "fixed",
             "Sample time of the attitude controller (the fast pole ~1/(wu^2 Ixx) needs about "
             "3 ms or less)", 1e-3, "s"),
    Variable("w1", "parameter", "fixed", "Weight omega_1 of the rate error (eq. 41)", _H.w1, "1"),
    Variable("w2", "parameter", "fixed", "Weight omega_2 of the angle error", _H.w2, "1"),
    Variable("w3", "parameter", "fixed", "Weight omega_3 of the integral error", _H.w3, "1"),
    Variable("wu", "parameter", "fixed", "Weight omega_u of the control effort", _H.wu, "1"),
    Variable("Ixx", "parameter", "fixed", "Nominal moment of inertia about body x", _H.Ixx,
             "kg.m2"),
    Variable("Iyy", "parameter", "fixed", "Nominal moment of inertia about body y", _H.Iyy,
             "kg.m2"),
    Variable("Izz", "parameter", "fixed", "Nominal moment of inertia about body z", _H.Izz,
             "kg.m2"),
    Variable("ref_filter_omega", "parameter", "fixed",
             "Natural frequency of the reference filter giving eta_d and its derivatives",
             _H.ref_filter_omega, "rad/s"),
    Variable("ref_filter_zeta", "parameter", "fixed", "Damping ratio of the reference filter",
             _H.ref_filter_zeta, "1"),
    Variable("torque_limits", "parameter", "fixed",
             "Saturate the commanded moments to +-tau_max (off = the paper's law)",
             _H.torque_limits, type="Boolean"),
    *(Variable(f"tau_max_{axis}", "parameter", "fixed",
               f"Bound of the {label} moment when torque_limits is on", _H.tau_max[i], "N.m")
      for i, (axis, label) in enumerate((("phi", "roll"), ("theta", "pitch"), ("psi", "yaw")))),
    Variable("anti_windup", "parameter", "fixed",
             "Hold the error integral of a saturated axis while its error would drive it "
             "further into saturation (needs torque_limits)", _H.anti_windup, type="Boolean"),
)
CALCULATED = (
    Variable("kd", "calculatedParameter", "fixed", "Scalar gain sqrt(w2^2 + 2 w1 w3)/w1 of eq. 41",
             unit="1/s", depends_on=("w1", "w2", "w3")),
    Variable("ki", "calculatedParameter", "fixed", "Scalar gain w3/w1 of eq. 41", unit="1/s2",
             depends_on=("w1", "w3")),
)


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

    description = ("Nonlinear H-infinity attitude controller of Raffo, Ortega and Rubio "
                   "(IFAC 2008), eqs. 34-41, with nominal inertia, integral action and a "
                   "reference filter for eta_d and its derivatives; sampled-data.")
    VARIABLES = INPUTS + OUTPUTS + PARAMETERS + CALCULATED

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
