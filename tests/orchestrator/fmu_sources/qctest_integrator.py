"""Test FMU: an explicit-Euler integrator x(t + h) = x(t) + h·u(t); x after doStep is at t + h."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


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
