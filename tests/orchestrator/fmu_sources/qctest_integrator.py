"""Test FMU: an explicit-Euler integrator x(t + h) = x(t) + h·u(t); x after doStep is at t + h."""

import ctypes as _ctypes

# pythonfmu 0.7 releases a reference to this module's namespace that it never took (see
# fmus/build.py); one extra reference per execution keeps the namespace alive.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))


from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402


class QcTestIntegrator(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.x = 0.0
        self.x0 = 1.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        self.x += step_size * self.u
        return True
