"""Algorithm: *how* the instances are stepped — fixed-step, multi-rate Gauss–Seidel or Jacobi.

Time grid: t_k = start + k·h, k = 0 … n, with h the base step. Instance i steps at every
r_i-th point, ``doStep(t_k, r_i·h)``, with the inputs set at t_k and held until its next step.

Signals live on one flat *bus* (a float64 array): every Real (FMI 3.0: Float64) output of
every instance, then the master's own signals (unconnected inputs, tunable parameters that
events change). An instance's inputs are gathered from the bus with one ``numpy.take`` and
sent with one ``fmi2SetReal`` (``fmi3SetFloat64``); its outputs come back with one
``fmi2GetReal`` (``fmi3GetFloat64``). FMI 2.0 and FMI 3.0 instances mix freely: the
algorithm sees only slaves. An instance's outputs are *published* to the bus when they
become valid:

- a sampled-data instance (a digital controller whose outputs after doStep(t, h) hold over
  [t, t + h)) publishes at once under Gauss–Seidel — the instances after it in the order see
  the value computed at t — and at the end of the macro step under Jacobi, where every
  instance steps on the values of the previous exchange (one step of delay);
- any other instance (outputs after doStep(t, H) belong to t + H) publishes them for t + H:
  :meth:`FixedStepAlgorithm.publish` after the observers of the last step before t + H.

The contract with the execution (libcosim's algorithm.hpp documents its call order the same
way): :meth:`~FixedStepAlgorithm.initialize` once; then for k = 0 … n − 1:
manipulators at t_k → :meth:`~FixedStepAlgorithm.do_step` (k) → observers at t_k →
:meth:`~FixedStepAlgorithm.publish` (k + 1); finally manipulators and observers at t_n. The
observers at t_k therefore see the continuous instances' outputs at t_k and what the
sampled-data instances computed at t_k (held when they did not step): exactly what an
in-process loop of a digital controller records.

When every instance is an FMU (:class:`~.slave.Slave`, FMI 2.0 or 3.0) and no connection is
manipulated, a step runs in compiled code (``_speedups.c``: the same gather, set, step, get
and publish, without the interpreter between the FMI calls, calling each instance's FMI 2.0
or 3.0 functions); otherwise, and for slaves written in Python (the tests' mocks), in the
Python loop of :meth:`FixedStepAlgorithm.do_step`. Both give the same bits (tested).

Gauss–Seidel order: an instance that reads a sampled-data output must step after its source;
a sampled-data instance that reads a continuous instance's output must step before it (to
see its value at t_k, not at t_k + h). A cycle of these constraints is an algebraic loop
between direct-feedthrough (sampled-data) instances: it is reported, with Jacobi as the way out.
"""

from __future__ import annotations

import time as _time
from collections.abc import Mapping

import numpy as np

from quadcosim.errors import UserError

from . import _speedups
from ._speedups import do_step as _step_compiled
from ._speedups import run_steps as _run_steps_compiled
from .slave import SlaveProtocol
from .structure import Scenario, event_parameters

#: :meth:`FixedStepAlgorithm.run_steps`' code for a step that left a NaN or inf on the bus.
NOT_FINITE = -2


def stepping_order(scenario: Scenario) -> tuple[list[str], list[str]]:
    """Gauss–Seidel order of the instances and warnings about a given order.

    Parameters
    ----------
    scenario : Scenario
        Its instances (which are sampled-data), connections, ``order`` and ``algorithm``.

    Returns
    -------
    order : list of str
        The scenario's ``order`` if given, else a topological order of the constraints above
        (ties kept in the scenario's order).
    warnings : list of str
        Constraints that a given order violates.

    Raises
    ------
    UserError
        An algebraic loop among sampled-data instances (under Gauss–Seidel).
    """
    instances = scenario.instances
    before: dict[str, set[str]] = {name: set() for name in instances}  # a must precede b
    for c in scenario.connections:
        src, dst = c.source[0], c.target[0]
        if src == dst:
            if instances[src].sampled_data:
                before[src].add(dst)  # direct feedthrough onto itself: a loop
            continue
        if instances[src].sampled_data:
            before[src].add(dst)
        elif instances[dst].sampled_data:
            before[dst].add(src)
    if scenario.order is not None:
        position = {name: i for i, name in enumerate(scenario.order)}
        warnings = [f"order puts {b} before {a}, so {b} steps on values of {a} that are not "
                    f"those at the communication point" for a in before for b in before[a]
                    if position[b] < position[a]]
        return list(scenario.order), warnings
    order: list[str] = []
    remaining = list(instances)
    while remaining:
        ready = [n for n in remaining
                 if not any(n in before[m] for m in remaining if m != n)]
        if not ready:
            if scenario.algorithm == "jacobi":
                return list(instances), []
            loop = _find_cycle(before, remaining)
            raise UserError(f"{scenario.origin}: connections: algebraic loop between the "
                            f"sampled-data instances {' -> '.join(loop)} (each needs the "
                            f"other's output at the same instant); break it with an instance "
                            f"that is not sampled_data, or use algorithm = 'jacobi'")
        order.append(ready[0])
        remaining.remove(ready[0])
    return order, []


def _find_cycle(before: dict[str, set[str]], nodes: list[str]) -> list[str]:
    """A cycle a -> b -> ... -> a in the precedence graph restricted to ``nodes``."""
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        if n in path:
            return path[path.index(n):] + [n]
        path.append(n)
        for m in sorted(before[n]):
            if m in nodes:
                found = visit(m)
                if found:
                    return found
        path.pop()
        return None

    for start in nodes:
        cycle = visit(start)
        if cycle:
            return cycle
    return nodes


class Bus:
    """The signals of a scenario on one float64 array, and where each one is.

    Slots: every Real output of every instance (instance by instance, model-description
    order), then the master's own signals: unconnected Real inputs and the tunable Real
    parameters that events change, each starting at its start value.

    Parameters
    ----------
    scenario : Scenario
        The instances, connections and events that decide the slots.

    Attributes
    ----------
    index : dict of (str, str) to int
        (instance, variable) → slot.
    values : ndarray
        The current value of every slot.
    base : dict of int to float
        Master-owned slot → its value before any manipulation (its start value).
    """

    def __init__(self, scenario: Scenario):
        self.index: dict[tuple[str, str], int] = {}  # in slot order
        self.outputs: dict[str, list[str]] = {}
        for name, inst in scenario.instances.items():
            self.outputs[name] = [v.name for v in inst.variables.values()
                                  if v.type == "Real" and v.causality == "output"]
            for var in self.outputs[name]:
                self._add(name, var)
        connected = scenario.connected_inputs
        event_params = set(event_parameters(scenario.instances, scenario.events))
        self.base: dict[int, float] = {}
        self.master_inputs: dict[str, list[str]] = {name: [] for name in scenario.instances}
        for name, inst in scenario.instances.items():
            for var in inst.variables.values():
                key = (name, var.name)
                unconnected_input = var.causality == "input" and key not in connected
                if var.type == "Real" and (unconnected_input or key in event_params):
                    start = inst.value(var.name)
                    self.base[self._add(name, var.name)] = float(start if start is not None
                                                                 else 0.0)
                    self.master_inputs[name].append(var.name)
        self.values = np.zeros(len(self.index))
        for slot, base in self.base.items():
            self.values[slot] = base

    def _add(self, instance: str, variable: str) -> int:
        slot = self.index[(instance, variable)] = len(self.index)
        return slot

    def offset(self, instance: str) -> int:
        """First slot of ``instance``'s outputs."""
        outputs = self.outputs[instance]
        return self.index[(instance, outputs[0])] if outputs else 0


class Port:
    """One instance as the algorithm steps it: its exchange function, buffers and counters.

    Parameters
    ----------
    slave : SlaveProtocol
        The running instance.
    scenario : Scenario
        For the instance's step, ratio, inputs and connections.
    bus : Bus
        Where its inputs come from and its outputs go.
    gauss_seidel : bool
        Publish a sampled-data instance's outputs at once (Gauss–Seidel) or at the end of the
        macro step (Jacobi).

    Attributes
    ----------
    in_src : ndarray of intp
        Bus slot of each input, in ``in_names`` order.
    faults : list of (int, Manipulation)
        Inputs whose delivered value a manipulation alters (a sensor fault), by position.
    fmu_time : float
        Wall time spent in the instance's FMI calls during stepping (s).
    calls : int
        Number of doStep calls.
    """

    def __init__(self, slave: SlaveProtocol, scenario: Scenario, bus: Bus,
                 gauss_seidel: bool):
        inst = scenario.instances[slave.name]
        connected = scenario.connected_inputs
        variables = inst.variables
        self.slave, self.name = slave, slave.name
        self.ratio, self.step, self.sampled_data = inst.ratio, inst.step, inst.sampled_data
        self.publish_now = inst.sampled_data and gauss_seidel
        out_names = bus.outputs[self.name]
        self.out_vr = np.array([variables[n].value_reference for n in out_names], dtype=np.uint32)
        self.out_buf = np.zeros(len(out_names))
        start = bus.offset(self.name)
        self.out_slice = slice(start, start + len(out_names))
        self.in_names = [v.name for v in variables.values() if v.type == "Real"
                         and v.causality == "input" and (self.name, v.name) in connected] \
            + bus.master_inputs[self.name]
        self.in_src = np.array([bus.index[connected.get((self.name, n), (self.name, n))]
                                for n in self.in_names], dtype=np.intp)
        self.in_vr = np.array([variables[n].value_reference for n in self.in_names],
                              dtype=np.uint32)
        self.in_buf = np.zeros(len(self.in_names))
        self.exchange = slave.exchange_function(self.in_vr, self.in_buf, self.out_vr,
                                                self.out_buf)
        self.faults: list = []
        self.fmu_time = 0.0
        self.calls = 0


class FixedStepAlgorithm:
    """Multi-rate fixed-step master over instantiated slaves (contract in the module docstring).

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario.
    slaves : mapping of str to SlaveProtocol
        One instantiated FMU per scenario instance, not yet set up.
    order : list of str
        Gauss–Seidel stepping order (also used, for determinism, by Jacobi).
    """

    def __init__(self, scenario: Scenario, slaves: Mapping[str, SlaveProtocol],
                 order: list[str]):
        self.scenario = scenario
        self.order = order
        self.bus = Bus(scenario)
        gauss_seidel = scenario.algorithm == "gauss-seidel"
        self.ports = {name: Port(slaves[name], scenario, self.bus, gauss_seidel)
                      for name in order}
        ports = self._ports = list(self.ports.values())  # in the stepping order
        self._continuous = [p for p in ports if not p.sampled_data]
        self._jacobi_sampled = [p for p in ports if p.sampled_data and not p.publish_now]
        self._faults = False
        self._stepper = None
        self._compiled = all(hasattr(p.slave, "fmi_functions") for p in ports)

    def _prepare_stepper(self) -> None:
        """The compiled stepper over the instances' FMI functions (after instantiation)."""
        specs = []
        for port in self._ports:
            specs.append((*port.slave.fmi_functions(), port.ratio, float(port.step),
                          port.publish_now, port.sampled_data and not port.publish_now,
                          port.in_vr, port.in_src, port.in_buf, port.out_vr, port.out_buf,
                          port.out_slice.start))
        self._stepper = _speedups.prepare(specs, self.bus.values)

    def set_faults(self, port: Port, faults: list) -> None:
        """Replace the manipulated inputs of ``port`` (fault injection, quadcosim events).

        Parameters
        ----------
        port : Port
            One of :attr:`ports`.
        faults : list of (int, Manipulation)
            Input position → the manipulation applied to the value it is delivered.
        """
        port.faults = faults
        self._faults = any(p.faults for p in self._ports)

    def statistics(self) -> dict[str, tuple[float, int]]:
        """Instance → (wall time in its FMI calls while stepping (s), doStep calls)."""
        compiled = _speedups.stats(self._stepper) if self._stepper is not None else \
            [(0.0, 0)] * len(self._ports)
        return {p.name: (p.fmu_time + c[0], p.calls + c[1])
                for p, c in zip(self._ports, compiled)}

    def initialize(self) -> None:
        """Set up every instance, initialise it, and publish its initial outputs.

        No exchange happens in initialisation mode: the first macro step (Gauss–Seidel)
        already gives every instance inputs consistent with the initial outputs.
        """
        sc = self.scenario
        for port in self._ports:
            port.slave.setup(sc.start_time, sc.stop_time)
        for port in self._ports:
            port.slave.exit_initialization()
        for port in self._ports:
            port.slave.read_reals(port.out_vr, port.out_buf)
            self.bus.values[port.out_slice] = port.out_buf
        if self._compiled:
            self._prepare_stepper()

    def do_step(self, k: int, t: float) -> None:
        """Step every instance due at t_k (inputs from the bus, sampled-data outputs published).

        Parameters
        ----------
        k : int
            Index of the communication point.
        t : float
            t_k (s).
        """
        if self._stepper is not None and not self._faults:
            failure = _step_compiled(self._stepper, k, t)
            if failure >= 0:
                self.raise_failure(failure, t)
            return
        bus = self.bus.values
        perf = _time.perf_counter
        for p in self._ports:
            if k % p.ratio:
                continue
            np.take(bus, p.in_src, out=p.in_buf)
            if p.faults:
                for position, manipulation in p.faults:
                    p.in_buf[position] = manipulation.value(p.in_buf[position], t)
            start = perf()
            p.exchange(t, p.step)
            p.fmu_time += perf() - start
            p.calls += 1
            if p.publish_now:
                bus[p.out_slice] = p.out_buf
        for p in self._jacobi_sampled:
            if k % p.ratio == 0:
                bus[p.out_slice] = p.out_buf

    @property
    def compiled(self) -> bool:
        """True when the steps run in compiled code (every instance an FMU, no connection
        manipulated): :meth:`run_steps` is then available."""
        return self._stepper is not None and not self._faults

    def run_steps(self, k: int, k_end: int, block: np.ndarray, filled: int,
                  record_index: np.ndarray, every: int,
                  check_finite: bool) -> tuple[int, int, int]:
        """Macro steps k … k_end − 1 in compiled code, with their recording (requires
        :attr:`compiled`).

        Each step is what the execution does with this algorithm when no manipulator acts
        and no observer watches single steps: :meth:`do_step` (k), the row of t_k recorded
        when k % ``every`` == 0, the bus checked for NaN and inf (``check_finite``), then
        :meth:`publish` (k + 1). The same bits as those calls one by one (tested).

        Parameters
        ----------
        k, k_end : int
            First step and the step to stop before.
        block : ndarray of shape (rows, 1 + len(record_index))
            Rows of recorded values: t_k, then the bus slots ``record_index``.
        filled : int
            Rows of ``block`` already used (< rows).
        record_index : ndarray of intp
            Bus slots recorded, in column order.
        every : int
            Record every ``every``-th communication point.
        check_finite : bool
            Stop at a step whose bus holds a NaN or an infinity.

        Returns
        -------
        k : int
            The next step to take; at a stop, the step that stopped (not published).
        filled : int
            Rows of ``block`` used now; the steps end early when it is full.
        code : int
            -1; :data:`NOT_FINITE` (the step's row is recorded); or ≥ 0: an FMI call of step
            k failed (its row is not recorded), to be raised by :meth:`raise_failure`.
        """
        return _run_steps_compiled(self._stepper, k, k_end, block, filled, record_index,
                                   every, self.scenario.start_time, self.scenario.base_step,
                                   check_finite)

    def raise_failure(self, failure: int, t: float) -> None:
        """Raise the SimulationError of a failure of the compiled steps (:meth:`do_step`,
        :meth:`run_steps`): the error the Python loop raises for that call
        (``_speedups.c``'s do_step documents the code).

        Parameters
        ----------
        failure : int
            The failure code the compiled steps returned (≥ 0).
        t : float
            The failing step's communication point (s).
        """
        port = self._ports[failure // 2048]
        slave = port.slave
        status, function = (failure % 2048) // 8, failure % 8
        if function >= 4:  # an FMI 3.0 step that returned OK, but stopped
            slave.step_stopped(function == 4, t, port.step)
        name = {1: slave.SET_REAL, 2: slave.step_function(port.step), 3: slave.GET_REAL}
        slave.check(status, name[function], t)

    def publish(self, k: int) -> None:
        """Publish the outputs of the continuous instances that belong to t_k.

        Parameters
        ----------
        k : int
            Index of the communication point the outputs now belong to.
        """
        bus = self.bus.values
        for p in self._continuous:
            if k % p.ratio == 0:
                bus[p.out_slice] = p.out_buf


__all__ = ["NOT_FINITE", "Bus", "FixedStepAlgorithm", "Port", "stepping_order"]
