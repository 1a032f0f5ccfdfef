"""WindDisturbance FMU: mean wind, Dryden turbulence and a 1-cosine gust of ``models.wind``,
and the drag force they put on the vehicle, for the plant's ``dist_fx`` … inputs."""

from __future__ import annotations

import math

from ..models.kernels import CompiledWind, wind_model
from ..models.wind import WindModel, WindParameters
from .base import SampledDataSlave
from .variables import WIND_INPUTS, WIND_OUTPUTS, WIND_PARAMETERS

# The tables of fmus/variables.py under the names the adapters and tests use
INPUTS, OUTPUTS, PARAMETERS = WIND_INPUTS, WIND_OUTPUTS, WIND_PARAMETERS
_AXES = ("x", "y", "z")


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
