"""The FMUs' interfaces as declarative tables, free of any FMI library.

One :class:`Interface` per FMU lists its variables once (:class:`Variable`: name, causality,
variability, description, start, unit, type, inclusive ``min``/``max``, the knowns an initial
value depends on), with its description, default experiment and, for a sampled-data
controller, the parameter holding its sample period. Both flavours of the FMUs take their
model descriptions from these tables, so that they cannot drift apart:

* the pythonfmu adapters (``fmus/base.py``, ``plant_fmu.py`` …) register these variables
  with pythonfmu and complete its modelDescription.xml (units, declared types, ranges,
  ``ModelStructure``, ``DefaultExperiment``, the vendor annotation);
* the native FMUs (``fmus/native/``) generate their FMI 2.0 and FMI 3.0 model descriptions
  and the C tables of their ``config.h`` from them.

Value references are the variables' indices in :attr:`Interface.variables`, in both flavours
and both FMI versions.

Units are SI (:data:`UNITS`: name → base-unit exponents); each unit has one declared type
(:data:`DECLARED_TYPES`). ``min``/``max`` are set only where the model enforces exactly that
inclusive bound (a parameter that must be > 0 has none: FMI's bounds are inclusive).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..models.parameters import (
    ESSPCParameters,
    HinfParameters,
    InitialState,
    QuadrotorParameters,
    RotorLimits,
)
from ..models.plant import MIN_INTERNAL_STEP
from ..models.trajectories import TRAJECTORY_KINDS, TrajectorySpec
from ..models.wind import WindParameters

VERSION = "0.1.0"
AUTHOR = COPYRIGHT = "quadcosim developers"
LICENSE = "MIT"
# The vendor annotation of a sampled-data controller (quadcosim.annotations, which reads it;
# the FMUs carry their own copy of its names, since they bundle no part of that package)
VENDOR_TOOL = "quadcosim"
SAMPLED_DATA_ELEMENT = "SampledData"
#: DefaultExperiment: the communication step a standard single-rate master should use, the
#: base step of the loop (s); a sampled-data controller samples at its own sample time inside
#: it (stepped at the sample time, a master would publish its outputs one period late,
#: docs/fmus.md); and the stop time of the paper's run (s).
DEFAULT_STEP = 1e-3
DEFAULT_STOP = 40.0
#: The FMUs' log categories (name → description), in this order.
LOG_CATEGORIES = {
    "logStatusWarning": "Messages with status fmi2Warning.",
    "logStatusError": "Messages with status fmi2Error: bad parameters, non-finite inputs, "
                      "wrong step sizes, failures of the model.",
    "logStatusFatal": "Messages with status fmi2Fatal.",
    "logEvents": "Life-cycle events: initialisation, sample instants of controllers.",
    "logAll": "All messages.",
}

# unit name -> SI base-unit exponents (FMI BaseUnit attributes)
UNITS = {
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "rad.s": {"rad": 1, "s": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2}, "s": {"s": 1},
    "1/s": {"s": -1}, "1/s2": {"s": -2}, "1": {},
    "kg/m3": {"kg": 1, "m": -3}, "m2": {"m": 2}, "N.s/m": {"kg": 1, "s": -1},
}
# unit name -> (declared type name, quantity)
DECLARED_TYPES = {
    "m": ("Position", "Length"), "m/s": ("Velocity", "Velocity"),
    "m/s2": ("Acceleration", "Acceleration"), "rad": ("Angle", "Angle"),
    "rad/s": ("AngularVelocity", "AngularVelocity"),
    "rad/s2": ("AngularAcceleration", "AngularAcceleration"),
    "rad.s": ("AngleIntegral", "AngleIntegral"),
    "N": ("Force", "Force"), "N.m": ("Torque", "Torque"), "kg": ("Mass", "Mass"),
    "kg.m2": ("MomentOfInertia", "MomentOfInertia"), "s": ("Time", "Time"),
    "1/s": ("Rate", "Frequency"), "1/s2": ("RateSquared", "FrequencySquared"),
    "1": ("Dimensionless", "Dimensionless"),
    "kg/m3": ("Density", "Density"), "m2": ("Area", "Area"),
    "N.s/m": ("DampingCoefficient", "DampingCoefficient"),
}


@dataclass(frozen=True)
class Variable:
    """One FMI variable of an FMU.

    Attributes
    ----------
    name : str
        FMI name, as listed in the interface tables of docs/fmus.md.
    causality : str
        ``input``, ``output``, ``parameter`` or ``calculatedParameter``.
    variability : str
        ``continuous``, ``discrete``, ``fixed`` or ``tunable``.
    description : str
        One line for the modelDescription.
    start : float, int, bool or str, optional
        Start value (required for inputs and parameters).
    unit : str, optional
        Key of :data:`UNITS` (Reals only).
    type : str
        ``Real``, ``Integer``, ``Boolean`` or ``String``.
    depends_on : tuple of str, optional
        For outputs and calculated parameters: the knowns (parameters, inputs) the initial value
        depends on; ``None`` means all of them.
    min, max : float, optional
        Inclusive bounds of a Real, in its unit, declared where the model enforces exactly
        that bound (None: none declared).
    """

    name: str
    causality: str
    variability: str
    description: str
    start: float | int | bool | str | None = None
    unit: str | None = None
    type: str = "Real"
    depends_on: tuple[str, ...] | None = None
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class Interface:
    """The FMI interface of one FMU, for both flavours and both FMI versions.

    Attributes
    ----------
    name : str
        Model name and model identifier (``QuadrotorPlant`` …).
    description : str
        One paragraph for the model description.
    variables : tuple of Variable
        Every variable; a variable's value reference is its index here.
    sample_period_parameter : str or None
        The parameter holding the sample period of a sampled-data controller (written as the
        ``SampledData`` vendor annotation); None for a continuous model.
    default_step, default_stop : float
        ``DefaultExperiment`` step and stop time (s).
    """

    name: str
    description: str
    variables: tuple[Variable, ...]
    sample_period_parameter: str | None = None
    default_step: float = DEFAULT_STEP
    default_stop: float = DEFAULT_STOP

    def variable(self, name: str) -> Variable:
        """The variable called ``name`` (KeyError if there is none)."""
        for var in self.variables:
            if var.name == name:
                return var
        raise KeyError(name)

    def value_reference(self, name: str) -> int:
        """The value reference of the variable called ``name``: its index in
        :attr:`variables` (KeyError if there is none)."""
        return self.variables.index(self.variable(name))


def real_inputs(names_units_descriptions, variability="continuous", start=0.0):
    """Input variables from (name, unit, description) triples.

    Parameters
    ----------
    names_units_descriptions : iterable of (str, str, str)
        FMI name, unit (a key of :data:`UNITS`) and one-line description of each input.
    variability : str
        ``continuous`` or ``discrete``, for every input.
    start : float
        Start value of every input, in its unit.

    Returns
    -------
    tuple of Variable
        Real inputs, in the order given.
    """
    return tuple(Variable(n, "input", variability, d, start, u)
                 for n, u, d in names_units_descriptions)


def held_outputs(names_units_descriptions):
    """Discrete outputs of a sampled-data controller from (name, unit, description) triples.

    Parameters
    ----------
    names_units_descriptions : iterable of (str, str, str)
        FMI name, unit (a key of :data:`UNITS`) and one-line description of each output; the
        description gets the note that the value is held between sample instants.

    Returns
    -------
    tuple of Variable
        Real outputs, in the order given.
    """
    return tuple(Variable(n, "output", "discrete",
                          d + "; held between sample instants, changes only in fmi2DoStep",
                          unit=u) for n, u, d in names_units_descriptions)


# -- QuadrotorPlant ------------------------------------------------------------------------
PLANT_INPUTS = real_inputs((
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
#: The plant's 12 states: (name, unit, description), the order of its state vector.
PLANT_STATE = (("x", "m", "Position along the inertial x axis"),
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

PLANT_OUTPUTS = tuple(Variable(n, "output", "continuous", d + " (state of the plant)", unit=u,
                               depends_on=(n + "0",)) for n, u, d in PLANT_STATE)
PLANT_ROTOR_OUTPUTS = tuple(
    Variable(f"rotor_thrust_{i}", "output", "continuous",
             f"Applied thrust of rotor {i} in rotor mode (0 otherwise)", unit="N",
             depends_on=())
    for i in range(1, 5))
PLANT_PARAMETERS = (
    Variable("m", "parameter", "fixed", "Mass of the vehicle", _P.m, "kg"),
    Variable("g", "parameter", "fixed", "Gravitational acceleration", _P.g, "m/s2", min=0.0),
    Variable("l", "parameter", "fixed", "Arm length (used in rotor mode)", _P.l, "m"),
    Variable("Ixx", "parameter", "fixed", "Moment of inertia about body x", _P.Ixx, "kg.m2"),
    Variable("Iyy", "parameter", "fixed", "Moment of inertia about body y", _P.Iyy, "kg.m2"),
    Variable("Izz", "parameter", "fixed", "Moment of inertia about body z", _P.Izz, "kg.m2"),
    *(Variable(n + "0", "parameter", "fixed", f"Initial value of {n}",
               getattr(_DEFAULT_STATE, n), u) for n, u, _ in PLANT_STATE),
    Variable("internal_step", "parameter", "fixed",
             "Largest RK4 step (>= 1e-6 s); a communication step h uses ceil(h/internal_step) "
             "equal steps",
             1e-3, "s", min=MIN_INTERNAL_STEP),
    Variable("rotor_mode", "parameter", "fixed",
             "Apply U1 and the moments through four limited rotors ('+' mixer)", False,
             type="Boolean"),
    Variable("thrust_min", "parameter", "fixed", "Lower thrust limit of each rotor (rotor mode)",
             _R.thrust_min, "N", min=0.0),
    Variable("thrust_max", "parameter", "fixed", "Upper thrust limit of each rotor (rotor mode)",
             _R.thrust_max, "N"),
    Variable("yaw_coefficient", "parameter", "fixed",
             "Reaction moment per unit thrust of a rotor (rotor mode)", _R.yaw_coefficient, "m"),
    *(Variable(f"rotor_efficiency_{i}", "parameter", "tunable",
               f"Fraction of its commanded thrust rotor {i} delivers (rotor mode; 0 = lost)",
               1.0, "1", min=0.0, max=1.0) for i in range(1, 5)),
)
PLANT_CALCULATED = (
    Variable("hover_thrust", "calculatedParameter", "fixed", "Thrust that balances gravity, m g",
             unit="N", depends_on=("m", "g")),
)
PLANT = Interface(
    "QuadrotorPlant",
    "Quadrotor helicopter, Lagrange-Euler model of Raffo, Ortega and Rubio (IFAC 2008), "
    "eqs. 1-17, fixed-step RK4; inputs thrust, generalised moments and disturbances; outputs "
    "the 12 states.",
    PLANT_INPUTS + PLANT_OUTPUTS + PLANT_ROTOR_OUTPUTS + PLANT_PARAMETERS + PLANT_CALCULATED)

# -- HinfAttitudeController ----------------------------------------------------------------
_H = HinfParameters()

HINF_INPUTS = real_inputs((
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
HINF_OUTPUTS = held_outputs((
    ("tau_phi", "N.m", "Roll moment command (eq. 40, sign-corrected)"),
    ("tau_theta", "N.m", "Pitch moment command"),
    ("tau_psi", "N.m", "Yaw moment command"),
    ("phi_d", "rad", "Filtered roll reference eta_d tracked by the law"),
    ("theta_d", "rad", "Filtered pitch reference"),
    ("psi_d", "rad", "Filtered yaw reference"),
    ("int_e_phi", "rad.s", "Integral of the roll error"),
    ("int_e_theta", "rad.s", "Integral of the pitch error"),
    ("int_e_psi", "rad.s", "Integral of the yaw error")))
HINF_PARAMETERS = (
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
HINF_CALCULATED = (
    Variable("kd", "calculatedParameter", "fixed", "Scalar gain sqrt(w2^2 + 2 w1 w3)/w1 of eq. 41",
             unit="1/s", depends_on=("w1", "w2", "w3")),
    Variable("ki", "calculatedParameter", "fixed", "Scalar gain w3/w1 of eq. 41", unit="1/s2",
             depends_on=("w1", "w3")),
)
HINF = Interface(
    "HinfAttitudeController",
    "Nonlinear H-infinity attitude controller of Raffo, Ortega and Rubio (IFAC 2008), "
    "eqs. 34-41, with nominal inertia, integral action and a reference filter for eta_d and "
    "its derivatives; sampled-data.",
    HINF_INPUTS + HINF_OUTPUTS + HINF_PARAMETERS + HINF_CALCULATED,
    sample_period_parameter="sample_time")

# -- ESSPCController ------------------------------------------------------------------------
# The same table as fmus/esspc_fmu.py's (which still defines its own: a test checks that the
# two are equal, Variable for Variable, until the adapter takes these)
_E = ESSPCParameters()
_S = TrajectorySpec()

ESSPC_INPUTS = real_inputs(((n, u, f"Measured {d[0].lower()}{d[1:]}") for n, u, d in PLANT_STATE),
                           start=0.0)
_ESSPC_OUT = (("U1", "N", "Thrust command"),
        ("phi_ref", "rad", "Roll reference for the attitude loop (eq. 19 inverted)"),
        ("theta_ref", "rad", "Pitch reference for the attitude loop"),
        ("psi_ref", "rad", "Yaw reference (from the trajectory)"),
        ("x_ref", "m", "x of the virtual reference vehicle at the last sample"),
        ("y_ref", "m", "y of the virtual reference vehicle at the last sample"),
        ("z_ref", "m", "z of the virtual reference vehicle at the last sample"),
        ("U1_ref", "N", "Thrust of the virtual reference vehicle"),
        ("ux", "1", "Applied virtual input u_x (eq. 19)"),
        ("uy", "1", "Applied virtual input u_y (eq. 19)"))
ESSPC_OUTPUTS = held_outputs(_ESSPC_OUT)
ESSPC_PARAMETERS = (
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
ESSPC_CALCULATED = (
    Variable("prediction_time_z", "calculatedParameter", "fixed",
             "Time covered by the height prediction, N2_z * sample_time", unit="s",
             depends_on=("N2_z", "sample_time")),
    Variable("prediction_time_xy", "calculatedParameter", "fixed",
             "Time covered by the x-y prediction, N2_xy * sample_time", unit="s",
             depends_on=("N2_xy", "sample_time")),
)

ESSPC = Interface(
    "ESSPCController",
    "Error-model state-space predictive controller (E-SSPC) of Raffo, Ortega and Rubio (IFAC "
    "2008), eqs. 18-27: thrust and roll/pitch/yaw references from the measured state and a "
    "reference trajectory; sampled-data, outputs held between samples.",
    ESSPC_INPUTS + ESSPC_OUTPUTS + ESSPC_PARAMETERS + ESSPC_CALCULATED,
    sample_period_parameter="sample_time")

# -- WindDisturbance ------------------------------------------------------------------------
# The same table as fmus/wind_fmu.py's (which still defines its own: a test checks that the
# two are equal, Variable for Variable, until the adapter takes these)
_W = WindParameters()
_AXES = ("x", "y", "z")

WIND_INPUTS = real_inputs((
    ("vx", "m/s", "Vehicle velocity along the inertial x axis (for the airspeed)"),
    ("vy", "m/s", "Vehicle velocity along the inertial y axis"),
    ("vz", "m/s", "Vehicle velocity along the inertial z axis"),
))
WIND_OUTPUTS = held_outputs((
    ("dist_fx", "N", "Drag force along the inertial x axis (to the plant's dist_fx)"),
    ("dist_fy", "N", "Drag force along the inertial y axis"),
    ("dist_fz", "N", "Drag force along the inertial z axis"),
    ("wind_x", "m/s", "Wind velocity along the inertial x axis"),
    ("wind_y", "m/s", "Wind velocity along the inertial y axis"),
    ("wind_z", "m/s", "Wind velocity along the inertial z axis (up)")))
WIND_PARAMETERS = (
    Variable("sample_time", "parameter", "fixed",
             "Sample time of the wind (the turbulence filters are discretised exactly for it)",
             1e-3, "s"),
    *(Variable(f"mean_wind_{a}", "parameter", "fixed", f"Mean wind along the inertial {a} axis",
               _W.mean[i], "m/s") for i, a in enumerate(_AXES)),
    *(Variable(f"sigma_{c}", "parameter", "fixed",
               f"Intensity of the Dryden turbulence component {c} ({what}); 0 = off",
               _W.sigma[i], "m/s")
      for i, (c, what) in enumerate((("u", "along the horizontal mean wind"),
                                     ("v", "horizontal, to the left of u"), ("w", "up")))),
    *(Variable(f"scale_length_{c}", "parameter", "fixed",
               f"Scale length L_{c} of the Dryden turbulence", _W.scale_length[i], "m")
      for i, c in enumerate("uvw")),
    Variable("turbulence_airspeed", "parameter", "fixed",
             "Speed V at which the frozen turbulence passes the vehicle (Taylor); for a slow "
             "vehicle, the mean wind speed", _W.airspeed, "m/s"),
    Variable("seed", "parameter", "fixed", "Seed of the turbulence's random numbers (>= 0)",
             _W.seed, type="Integer"),
    Variable("gust_start", "parameter", "fixed", "Start of the 1-cosine gust", _W.gust_start,
             "s"),
    Variable("gust_duration", "parameter", "fixed", "Duration of the 1-cosine gust",
             _W.gust_duration, "s"),
    *(Variable(f"gust_{a}", "parameter", "fixed",
               f"Peak of the 1-cosine gust along the inertial {a} axis; 0 = no gust",
               _W.gust_amplitude[i], "m/s") for i, a in enumerate(_AXES)),
    Variable("air_density", "parameter", "fixed", "Air density (ISA sea level 1.225)",
             _W.air_density, "kg/m3"),
    *(Variable(f"drag_area_{a}", "parameter", "fixed",
               f"Drag coefficient times reference area along {a} (quadratic drag)",
               _W.drag_area[i], "m2") for i, a in enumerate(_AXES)),
    *(Variable(f"linear_drag_{a}", "parameter", "fixed",
               f"Linear (rotor) drag coefficient along {a}", _W.linear_drag[i], "N.s/m")
      for i, a in enumerate(_AXES)),
)
WIND = Interface(
    "WindDisturbance",
    "Wind on a quadrotor: mean wind, seeded Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797 "
    "forms, sampled exactly) and a 1-cosine gust; outputs the drag force for the plant's "
    "disturbance inputs dist_fx, dist_fy, dist_fz (N, inertial frame) from the vehicle's "
    "velocity; sampled-data.",
    WIND_INPUTS + WIND_OUTPUTS + WIND_PARAMETERS,
    sample_period_parameter="sample_time")

#: FMU name → its interface, for the FMUs whose tables live here.
INTERFACES = {i.name: i for i in (PLANT, HINF, ESSPC, WIND)}

__all__ = ["AUTHOR", "COPYRIGHT", "DECLARED_TYPES", "DEFAULT_STEP", "DEFAULT_STOP", "ESSPC", "HINF",
           "INTERFACES", "LICENSE", "LOG_CATEGORIES", "PLANT", "PLANT_STATE",
           "SAMPLED_DATA_ELEMENT", "UNITS", "VENDOR_TOOL", "VERSION", "WIND", "Interface",
           "Variable",
           "held_outputs", "real_inputs"]
