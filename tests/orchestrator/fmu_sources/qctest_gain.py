"""Test FMU: a sampled-data gain y = k·u (y computed in doStep(t, h) from u at t)."""

import ctypes as _ctypes

# pythonfmu 0.7 releases a reference to this module's namespace that it never took (see
# fmus/build.py); one extra reference per execution keeps the namespace alive.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))


from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402


class QcTestGain(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.k = 2.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u
        return True
