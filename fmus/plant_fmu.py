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
from .base import QuadcosimSlave, Variable, real_inputs

INPUTS = real_inputs((
    ("U1", "N", "Total rotor thrust along the body z axis"),
    ("tau_phi", "N.m", "Generalised roll moment (right-hand side of eq. 16)"),
    ("tau_theta", "N.m", "Generalised pitch moment"),
    ("tau_psi", "N.m", "Generalised yaw moment"),
    ("dist_fx", "N", "Disturbance force along the inertial x axis (A_x of eq. 15)"),
    ("dist_fy", "N", "Disturbance force along the inertial y axis (A_y)"),
    ("dist_fz", "N", "Disturbance force along the inertial z axis (A_z)"),
    ("dist_tau_phi", "N.m", "Disturbance roll moment added to tau_phi (A_p)"),
    ("dist_tau_theta", "N.m", "Disturbance pitch moment added to tau_theta (A_q)"),
    ("dist_tau_psi", "N.m", "Disturbance yaw moment added to tau_psi (A_r)"),
))
STATE = (("x", "m", "Position along the inertial x axis"),
         ("y", "m", "Position along the inertial y axis"),
         ("z", "m", "Height (inertial z axis, up)"),
         ("vx", "m/s", "Velocity along the inertial x axis"),
         ("vy", "m/s", "Velocity along the inertial y axis"),
         ("vz", "m/s", "Velocity along the inertial z axis"),
         ("phi", "rad", "Roll angle (Z-Y-X Euler angles)"),
         ("theta", "rad", "Pitch angle"),
         ("psi", "rad", "Yaw angle"),
         ("dphi", "rad/s", "Roll angle rate"),
         ("dtheta", "rad/s", "Pitch angle rate"),
         ("dpsi", "rad/s", "Yaw angle rate"))
_DEFAULT_STATE = InitialState()
_P = QuadrotorParameters()
_R = RotorLimits()

OUTPUTS = tuple(Variable(n, "output", "continuous", d + " (state of the plant)", unit=u,
                         depends_on=(n + "0",)) for n, u, d in STATE)
ROTOR_OUTPUTS = tuple(
    Variable(f"rotor_thrust_{i}", "output", "continuous",
             f"Applied thrust of rotor {i} in rotor mode (0 otherwise)", unit="N",
             depends_on=())
    for i in range(1, 5))
PARAMETERS = (
    Variable("m", "parameter", "fixed", "Mass of the vehicle", _P.m, "kg"),
    Variable("g", "parameter", "fixed", "Gravitational acceleration", _P.g, "m/s2"),
    Variable("l", "parameter", "fixed", "Arm length (used in rotor mode)", _P.l, "m"),
    Variable("Ixx", "parameter", "fixed", "Moment of inertia about body x", _P.Ixx, "kg.m2"),
    Variable("Iyy", "parameter", "fixed", "Moment of inertia about body y", _P.Iyy, "kg.m2"),
    Variable("Izz", "parameter", "fixed", "Moment of inertia about body z", _P.Izz, "kg.m2"),
    *(Variable(n + "0", "parameter", "fixed", f"Initial value of {n}",
               getattr(_DEFAULT_STATE, n), u) for n, u, _ in STATE),
    Variable("internal_step", "parameter", "fixed",
             "Largest RK4 step (>= 1e-6 s); a communication step h uses ceil(h/internal_step) "
             "equal steps",
             1e-3, "s"),
    Variable("rotor_mode", "parameter", "fixed",
             "Apply U1 and the moments through four limited rotors ('+' mixer)", False,
             type="Boolean"),
    Variable("thrust_min", "parameter", "fixed", "Lower thrust limit of each rotor (rotor mode)",
             _R.thrust_min, "N"),
    Variable("thrust_max", "parameter", "fixed", "Upper thrust limit of each rotor (rotor mode)",
             _R.thrust_max, "N"),
    Variable("yaw_coefficient", "parameter", "fixed",
             "Reaction moment per unit thrust of a rotor (rotor mode)", _R.yaw_coefficient, "m"),
    *(Variable(f"rotor_efficiency_{i}", "parameter", "tunable",
               f"Fraction of its commanded thrust rotor {i} delivers (rotor mode; 0 = lost)",
               1.0, "1") for i in range(1, 5)),
)
CALCULATED = (
    Variable("hover_thrust", "calculatedParameter", "fixed", "Thrust that balances gravity, m g",
             unit="N", depends_on=("m", "g")),
)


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

    description = ("Quadrotor helicopter, Lagrange-Euler model of Raffo, Ortega and Rubio "
                   "(IFAC 2008), eqs. 1-17, fixed-step RK4; inputs thrust, generalised moments "
                   "and disturbances; outputs the 12 states.")
    VARIABLES = INPUTS + OUTPUTS + ROTOR_OUTPUTS + PARAMETERS + CALCULATED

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
