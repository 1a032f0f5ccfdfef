"""Algorithm: *how* the instances are stepped — fixed-step, multi-rate Gauss–Seidel or Jacobi.

Time grid: t_k = start + k·h, k = 0 … n, with h the base step. Instance i steps at every
r_i-th point, ``doStep(t_k, r_i·h)``, with the inputs set at t_k and held until its next step.

Signals live on one flat *bus* (a float64 array): every Real output of every instance, then
the master's own signals (unconnected inputs, tunable parameters that events change). An
instance's inputs are gathered from the bus with one ``numpy.take`` and sent with one
``fmi2SetReal``; its outputs come back with one ``fmi2GetReal``. An instance's outputs are
*published* to the bus when they become valid:

- a sampled-data instance (``sampled_data = true``: a digital controller whose outputs after
  doStep(t, h) hold over [t, t + h)) publishes at once under Gauss–Seidel — the instances
  after it in the order see the value computed at t — and at the end of the macro step under
  Jacobi, where every instance steps on the values of the previous exchange (one step of
  delay);
- any other instance (outputs after doStep(t, H) belong to t + H) publishes at t + H.

Recording row k is taken after the macro step at t_k: the published outputs of continuous
instances at t_k and the outputs the sampled-data instances computed at t_k (held when they
did not step). This is exactly the in-process loop's recording (models/closed_loop.py).

Gauss–Seidel order: an instance that reads a sampled-data output must step after its source;
a sampled-data instance that reads a continuous instance's output must step before it (to
see its value at t_k, not at t_k + h). A cycle of these constraints is an algebraic loop
between direct-feedthrough (sampled-data) instances: it is reported, with Jacobi as the way out.
"""

from __future__ import annotations

import ctypes
import time as _time
from collections.abc import Callable

import numpy as np

from quadcosim.errors import UserError

from .events import Manipulation, event_step
from .scenario import Scenario
from .slave import SimulationError, Slave


def stepping_order(scenario: Scenario) -> tuple[list[str], list[str]]:
    """Gauss–Seidel order of the instances and warnings about a given order.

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
            loop = _find_cycle(before, remaining)
            if scenario.algorithm == "jacobi":
                return list(instances), []
            raise UserError(f"{scenario.path}: connections: algebraic loop between the "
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


class _Port:
    """Precomputed FMI call arguments and buffers of one instance (no per-step allocation)."""

    def __init__(self, slave: Slave, out_names: list[str], out_offset: int,
                 in_names: list[str], in_src: list[int], publish_now: bool):
        variables = slave.instance.variables
        self.slave = slave
        self.name = slave.name
        self.component = slave.component
        self.ratio = slave.instance.ratio
        self.step = slave.instance.step
        self.sampled_data = slave.instance.sampled_data
        self.publish_now = publish_now
        self.set_real = slave.dll.fmi2SetReal
        self.get_real = slave.dll.fmi2GetReal
        self.do_step = slave.dll.fmi2DoStep
        self.n_out = len(out_names)
        self.out_vr = (ctypes.c_uint * self.n_out)(*(variables[n].value_reference
                                                      for n in out_names))
        self.out_buf = np.zeros(self.n_out)
        self.out_ptr = self.out_buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.out_slice = slice(out_offset, out_offset + self.n_out)
        self.n_in = len(in_names)
        self.in_names = in_names
        self.in_vr = (ctypes.c_uint * self.n_in)(*(variables[n].value_reference
                                                    for n in in_names))
        self.in_src = np.array(in_src, dtype=np.intp)
        self.in_buf = np.zeros(self.n_in)
        self.in_ptr = self.in_buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        # (position in in_buf, Manipulation) of connections that events alter: a sensor fault.
        self.faults: list[tuple[int, Manipulation]] = []
        self.fmu_time = 0.0
        self.calls = 0

    def get_outputs(self, t: float | None) -> None:
        if self.n_out:
            self.slave.check(self.get_real(self.component, self.out_vr, self.n_out,
                                           self.out_ptr), "fmi2GetReal", t)


class FixedStepMaster:
    """Multi-rate fixed-step master over instantiated slaves.

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario.
    slaves : dict of str to Slave
        One instantiated FMU per scenario instance, not yet set up.
    order : list of str
        Gauss–Seidel stepping order (also used, for determinism, by Jacobi).
    """

    def __init__(self, scenario: Scenario, slaves: dict[str, Slave], order: list[str]):
        self.scenario = scenario
        self.slaves = slaves
        self.order = order
        self.gauss_seidel = scenario.algorithm == "gauss-seidel"
        self.rows = 0
        self.applied_events: list[dict] = []
        connected = scenario.connected_inputs
        # Bus layout: outputs per instance, then the master's own signals.
        self.index: dict[tuple[str, str], int] = {}
        out_names: dict[str, list[str]] = {}
        offsets: dict[str, int] = {}
        for name, inst in scenario.instances.items():
            offsets[name] = len(self.index)
            out_names[name] = [v.name for v in inst.variables.values()
                               if v.type == "Real" and v.causality == "output"]
            for var in out_names[name]:
                self.index[(name, var)] = len(self.index)
        self.slot_base: dict[int, float] = {}  # master-owned slot -> its base (start) value
        master_inputs: dict[str, list[str]] = {name: [] for name in scenario.instances}
        event_params = {e.variable for e in scenario.events
                        if scenario.instances[e.variable[0]].variables[e.variable[1]].causality
                        == "parameter"}
        for name, inst in scenario.instances.items():
            for var in inst.variables.values():
                key = (name, var.name)
                unconnected_input = var.causality == "input" and key not in connected
                if var.type == "Real" and (unconnected_input or key in event_params):
                    self.index[key] = len(self.index)
                    start = inst.parameters.get(var.name, var.start)
                    self.slot_base[self.index[key]] = float(start if start is not None else 0.0)
                    master_inputs[name].append(var.name)
        self.bus = np.zeros(len(self.index))
        for slot, base in self.slot_base.items():
            self.bus[slot] = base
        self.ports: dict[str, _Port] = {}
        for name in scenario.instances:
            inst = scenario.instances[name]
            in_names = [v.name for v in inst.variables.values()
                        if v.type == "Real" and v.causality == "input" and (name, v.name)
                        in connected] + master_inputs[name]
            in_src = [self.index[connected[(name, n)]] if (name, n) in connected
                      else self.index[(name, n)] for n in in_names]
            publish_now = inst.sampled_data and self.gauss_seidel
            self.ports[name] = _Port(slaves[name], out_names[name], offsets[name], in_names,
                                     in_src, publish_now)
        self.record_index = np.array([self.index[v] for v in scenario.record_variables],
                                     dtype=np.intp)
        self._resolve_events()

    def _resolve_events(self) -> None:
        """Event targets: a master-owned bus slot, or the connections into inputs (faults)."""
        sc = self.scenario
        connected = sc.connected_inputs
        self.manipulations: dict[tuple[str, str], Manipulation] = {}
        self.event_targets: dict[tuple[str, str], tuple[str, object]] = {}
        for event in sc.events:
            key = event.variable
            if key in self.event_targets:
                continue
            self.manipulations[key] = Manipulation()
            var = sc.instances[key[0]].variables[key[1]]
            if var.causality == "output":
                consumers = [c.target for c in sc.connections if c.source == key]
            elif key in connected:
                consumers = [key]
            else:
                self.event_targets[key] = ("slot", self.index[key])
                continue
            positions = [(t[0], self.ports[t[0]].in_names.index(t[1])) for t in consumers]
            self.event_targets[key] = ("connection", positions)
        self.event_steps = [event_step(e, sc.start_time, sc.base_step) for e in sc.events]

    def _apply_events(self, k: int, t: float) -> None:
        while self._next_event < len(self.event_steps) and self.event_steps[self._next_event] <= k:
            event = self.scenario.events[self._next_event]
            self._next_event += 1
            manipulation = self.manipulations[event.variable]
            manipulation.apply_event(event, t)
            kind, target = self.event_targets[event.variable]
            if kind == "slot":
                self.bus[target] = manipulation.value(self.slot_base[target], t)
                if manipulation.ramping(t) and target not in self._ramping:
                    self._ramping.append(target)
            else:
                for instance, position in target:
                    port = self.ports[instance]
                    port.faults = [(p, m) for p, m in port.faults if p != position]
                    if manipulation.active:
                        port.faults.append((position, manipulation))
            self.applied_events.append({"time_s": t, "event": event.label,
                                        "value": event.value})
        if self._ramping:
            slot_manipulation = {self.index[key]: m for key, m in self.manipulations.items()
                                 if self.event_targets[key][0] == "slot"}
            for slot in list(self._ramping):
                manipulation = slot_manipulation[slot]
                self.bus[slot] = manipulation.value(self.slot_base[slot], t)
                if not manipulation.ramping(t):
                    self._ramping.remove(slot)

    def initialize(self) -> None:
        """Set up every instance, initialise it, and publish its initial outputs.

        No exchange happens in initialisation mode: the first macro step (Gauss–Seidel)
        already gives every instance inputs consistent with the initial outputs.
        """
        sc = self.scenario
        for name in self.order:
            self.slaves[name].setup(sc.start_time, sc.stop_time)
        for name in self.order:
            self.slaves[name].exit_initialization()
        for name in self.order:
            port = self.ports[name]
            port.get_outputs(None)
            self.bus[port.out_slice] = port.out_buf

    def run(self, table: np.ndarray, on_rows: Callable[[int], None],
            on_progress: Callable[[float], None] | None = None) -> int:
        """Step from start to stop, filling ``table`` (time, then the recorded variables).

        Parameters
        ----------
        table : ndarray of shape (n_rows, 1 + n_recorded)
            Preallocated result table, filled row by row.
        on_rows : callable
            Called with the number of rows filled so far, every few hundred rows and at the
            end (the incremental writer).
        on_progress : callable, optional
            Called with the simulated time (s) about 200 times per run.

        Returns
        -------
        int
            Number of rows filled (all of them unless an exception propagates; the rows
            filled before it are reported through ``on_rows`` first).
        """
        sc = self.scenario
        h, t0, n = sc.base_step, sc.start_time, sc.n_steps
        bus = self.bus
        ports = [self.ports[name] for name in self.order]
        continuous = [p for p in ports if not p.sampled_data]
        jacobi_sampled = [p for p in ports if p.sampled_data and not p.publish_now]
        record_every, record_index = sc.record_every, self.record_index
        record_all = np.array_equal(record_index, np.arange(bus.size))
        flush_every = max(1, 500 // record_every) * record_every
        progress_every = max(1, n // 200)
        self._next_event, self._ramping, self.applied_events = 0, [], []
        perf = _time.perf_counter
        row = self.rows = 0
        for k in range(n + 1):
            t = t0 + k * h
            if k:
                for p in continuous:
                    if k % p.ratio == 0:
                        bus[p.out_slice] = p.out_buf
            if self._next_event < len(self.event_steps) or self._ramping:
                self._apply_events(k, t)
            if k < n:
                for p in ports:
                    if k % p.ratio:
                        continue
                    np.take(bus, p.in_src, out=p.in_buf)
                    if p.faults:
                        for position, manipulation in p.faults:
                            p.in_buf[position] = manipulation.value(p.in_buf[position], t)
                    start = perf()
                    status = p.set_real(p.component, p.in_vr, p.n_in, p.in_ptr)
                    if status:
                        p.slave.check(status, "fmi2SetReal", t)
                    status = p.do_step(p.component, t, p.step, 1)
                    if status:
                        p.slave.check(status, f"fmi2DoStep(h = {p.step:g} s)", t)
                    status = p.get_real(p.component, p.out_vr, p.n_out, p.out_ptr)
                    if status:
                        p.slave.check(status, "fmi2GetReal", t)
                    p.fmu_time += perf() - start
                    p.calls += 1
                    if p.publish_now:
                        bus[p.out_slice] = p.out_buf
                for p in jacobi_sampled:
                    if k % p.ratio == 0:
                        bus[p.out_slice] = p.out_buf
            if k % record_every == 0:
                line = table[row]
                line[0] = t
                if record_all:
                    line[1:] = bus
                else:
                    np.take(bus, record_index, out=line[1:])
                row += 1
                self.rows = row
                if row % flush_every == 0:
                    on_rows(row)
            if on_progress is not None and k % progress_every == 0:
                on_progress(t)
        on_rows(row)
        if not np.all(np.isfinite(table[:row, 1:])):
            bad = int(np.argmax(~np.all(np.isfinite(table[:row, 1:]), axis=1)))
            raise SimulationError(f"{sc.path}: the co-simulation diverged: non-finite values "
                                  f"at t = {table[bad, 0]:.6g} s")
        return row


__all__ = ["FixedStepMaster", "stepping_order"]
