"""Pure-Python mock slaves: the master's tests without FMUs (libcosim's tests/mock_slave.hpp).

A mock model is a step function over a dict of variable values; :func:`mock_resolver`
describes it to ``resolve_scenario`` (an ``fmu = "mock:integrator"`` instance) and
:func:`mock_slave_factory` gives ``run`` one :class:`MockSlave` per instance. Each slave
records every call it receives, so tests can check what the algorithm did, in what order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadcosim.errors import SimulationError
from quadcosim.orchestrator.structure import FmuDescription, ModelVariable


@dataclass(frozen=True)
class MockModel:
    """A model: variables (name → (causality, variability, start)), a step, sampled or not."""

    variables: dict
    step: object  # step(values: dict, t: float, h: float) -> None
    period_parameter: str | None = None


def _integrator_step(v, t, h):
    v["x"] = v["x"] + h * v["u"]  # forward Euler: x after doStep(t, h) is x(t + h)


def _gain_step(v, t, h):
    v["y"] = v["k"] * v["u"]  # sampled data: y over [t, t + h) from u at t


def _failing_step(v, t, h):
    if t >= v["fail_at"] - 1e-12:
        raise SimulationError(f"mock failure at t = {t:g} s", time=t)
    v["y"] = t + h


MODELS = {
    "integrator": MockModel({"u": ("input", "continuous", 0.0),
                             "x": ("output", "continuous", None),
                             "x0": ("parameter", "fixed", 1.0)}, _integrator_step),
    "gain": MockModel({"u": ("input", "continuous", 0.0), "y": ("output", "discrete", None),
                       "k": ("parameter", "tunable", 2.0)}, _gain_step),
    "sampled_gain": MockModel({"u": ("input", "continuous", 0.0),
                               "y": ("output", "discrete", None),
                               "k": ("parameter", "tunable", 2.0),
                               "T": ("parameter", "fixed", 0.05)}, _gain_step, "T"),
    "failing": MockModel({"y": ("output", "discrete", None),
                          "fail_at": ("parameter", "fixed", 0.5)}, _failing_step),
}


def describe(kind: str) -> FmuDescription:
    model = MODELS[kind]
    variables = {name: ModelVariable(name, vr, "Real", causality, variability, start, "1")
                 for vr, (name, (causality, variability, start))
                 in enumerate(model.variables.items())}
    return FmuDescription(Path(f"mock:{kind}"), guid=kind, model_name=kind,
                          model_identifier=kind, variables=variables, default_step=None,
                          sample_period_parameter=model.period_parameter)


def mock_resolver(spec: str, base_dir: Path, where: str) -> FmuDescription:
    return describe(spec.removeprefix("mock:"))


class MockSlave:
    """A running mock model: the SlaveProtocol of quadcosim.orchestrator.slave."""

    def __init__(self, instance):
        self.name, self.warnings = instance.name, 0
        self.model = MODELS[str(instance.fmu.path).removeprefix("mock:")]
        self.by_vr = {v.value_reference: v.name for v in instance.variables.values()}
        self.values = {v.name: (v.start if v.start is not None else 0.0)
                       for v in instance.variables.values()}
        self.values.update(instance.parameters)
        self.calls: list[tuple] = []
        self.freed = False

    def setup(self, start_time: float, stop_time: float) -> None:
        self.calls.append(("setup", start_time, stop_time))

    def exit_initialization(self) -> None:
        if "x" in self.values and "x0" in self.values:
            self.values["x"] = self.values["x0"]
        self.calls.append(("exit_initialization",))

    def read_reals(self, value_references, out) -> None:
        out[:] = [self.values[self.by_vr[int(vr)]] for vr in value_references]

    def exchange_function(self, in_vr, in_buf, out_vr, out_buf):
        inputs = [self.by_vr[int(vr)] for vr in in_vr]
        outputs = [self.by_vr[int(vr)] for vr in out_vr]

        def exchange(t: float, h: float) -> None:
            for name, value in zip(inputs, in_buf.tolist()):
                self.values[name] = value
            self.calls.append(("step", t, h, dict(zip(inputs, in_buf.tolist()))))
            self.model.step(self.values, t, h)
            out_buf[:] = np.array([self.values[name] for name in outputs])

        return exchange

    def free(self) -> None:
        self.freed = True


class MockSlaves:
    """A slave factory that remembers the slaves it made (``slaves[name]``)."""

    def __init__(self):
        self.slaves: dict[str, MockSlave] = {}

    def __call__(self, instance) -> MockSlave:
        slave = self.slaves[instance.name] = MockSlave(instance)
        return slave
