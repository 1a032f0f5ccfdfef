"""WindDisturbance FMU: mean wind, Dryden turbulence and a 1-cosine gust of ``models.wind``,
and the drag force they put on the vehicle, for the plant's ``dist_fx`` … inputs."""

from __future__ import annotations

import math

from ..models.kernels import CompiledWind, wind_model
from ..models.wind import WindModel, WindParameters
from .base import SampledDataSlave, Variable, held_outputs, real_inputs

_W = WindParameters()

INPUTS = real_inputs((
    ("vx", "m/s", "Vehicle velocity along the inertial x axis (for the airspeed)"),
    ("vy", "m/s", "Vehicle velocity along the inertial y axis"),
    ("vz", "m/s", "Vehicle velocity along the inertial z axis"),
))
_OUT = (("dist_fx", "N", "Drag force along the inertial x axis (to the plant's dist_fx)"),
        ("dist_fy", "N", "Drag force along the inertial y axis"),
        ("dist_fz", "N", "Drag force along the inertial z axis"),
        ("wind_x", "m/s", "Wind velocity along the inertial x axis"),
        ("wind_y", "m/s", "Wind velocity along the inertial y axis"),
        ("wind_z", "m/s", "Wind velocity along the inertial z axis (up)"))
OUTPUTS = held_outputs(_OUT)
_AXES = ("x", "y", "z")
PARAMETERS = (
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


def build_model(values) -> WindModel:
    """The wind model of this FMU from the values of its parameters (on the C kernels when
    they are there, :func:`quadcosim.models.kernels.use_compiled`).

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

    def axes(prefix, names=_AXES):
        return tuple(v(f"{prefix}{n}") for n in names)

    params = WindParameters(
        mean=axes("mean_wind_"), sigma=axes("sigma_", "uvw"),
        scale_length=axes("scale_length_", "uvw"), airspeed=v("turbulence_airspeed"),
        seed=v("seed"), gust_start=v("gust_start"), gust_duration=v("gust_duration"),
        gust_amplitude=axes("gust_"), air_density=v("air_density"),
        drag_area=axes("drag_area_"), linear_drag=axes("linear_drag_"))
    return wind_model(params, v("sample_time"))


class WindDisturbance(SampledDataSlave):
    """Wind on the quadrotor: mean + Dryden turbulence (MIL-F-8785C) + 1-cosine gust, and the
    drag force, sampled-data (the wind and the force are held over each sample)."""

    description = ("Wind on a quadrotor: mean wind, seeded Dryden turbulence (MIL-F-8785C / "
                   "MIL-HDBK-1797 forms, sampled exactly) and a 1-cosine gust; outputs the "
                   "drag force for the plant's disturbance inputs dist_fx, dist_fy, dist_fz "
                   "(N, inertial frame) from the vehicle's velocity; sampled-data.")
    VARIABLES = INPUTS + OUTPUTS + PARAMETERS

    def _setup(self) -> None:
        self._setup_sampling()
        self.model = build_model(self.parameter_values())
        self._in = self.vr("vx")
        self._out = self.vr("dist_fx")
        self._advance = (self.model.io_sampler(self._reals, self._in, self._out)
                         if isinstance(self.model, CompiledWind) else self._python_sample)

    def _python_sample(self, t: float) -> bool:
        air = self.model.sample(t, self._reals[self._in:self._in + 3])
        values = (*air["force"], *air["wind"])
        if not all(map(math.isfinite, values)):
            return False
        self._reals[self._out:self._out + 6] = values
        return True

    def _sample(self, t: float) -> None:
        if not self._advance(t):
            self._error(f"the wind model produced a non-finite value at t = {t} s")
