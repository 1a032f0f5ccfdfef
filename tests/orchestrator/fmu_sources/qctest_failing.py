"""Test FMU: y = t, failing in doStep from t = fail_at on (returning False, or raising)."""

import ctypes as _ctypes

# pythonfmu 0.7 releases a reference to this module's namespace that it never took (see
# fmus/build.py); one extra reference per execution keeps the namespace alive.
_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))


from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String  # noqa: E402


class QcTestFailing(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.fail_at = 1.0
        self.mode = "raise"
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(String("mode", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at - 1e-12:
            if self.mode == "raise":
                raise RuntimeError(f"injected failure at t = {current_time:g} s")
            return False
        self.y = current_time + step_size
        return True
