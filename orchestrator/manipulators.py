"""Manipulators: what the master changes during a run (libcosim's manipulators).

A manipulator is called at the start of every macro step, before the algorithm steps the
instances (:class:`Manipulator`; the execution's contract is in :mod:`.execution`).
:class:`ScenarioEvents` carries out the scenario's ``[[events]]``; a user adds others from
Python (``quadcosim.orchestrator.run(..., manipulators=[...])``).

A scenario event at time t (s) acts on one Real variable from the step that starts at the
first communication point ≥ t. Actions:

``set``
    Replace the variable's value by ``value`` (a disturbance step, a stuck sensor).
``bias``
    Add ``value`` to it (a biased sensor; a disturbance on top of another).
``ramp``
    Add an offset that grows linearly from 0 to ``value`` over ``duration`` s and then stays
    (a drifting sensor, a slowly rising disturbance).
``reset``
    Remove every manipulation: the variable is back to its start value (unconnected input,
    tunable parameter) or to its source's value (connected input or output).

What "the variable's value" is depends on the variable:

- an unconnected input or a tunable parameter is a signal the master owns (a bus slot set
  at every step of its instance); the manipulation replaces the slot's value;
- a connected input, or an output with consumers, is a connection: the master alters the
  value it delivers (to that input, or to every input the output feeds) — a sensor fault
  (fault injection). The recorded output itself stays the true value.

A lost rotor in the plant's rotor mode is a ``set`` of ``plant.rotor_efficiency_N`` to 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .structure import Event

if TYPE_CHECKING:  # pragma: no cover
    from .execution import Execution


class Manipulator:
    """Base of the manipulators: no-op hooks a subclass overrides.

    ``attach`` is called once, after the instances are initialised; ``step_commencing``
    at the communication points t_k (k = 0 … n) before the instances due at t_k step: at
    every one, unless :meth:`next_step` says that the manipulator does nothing before a later
    one (the steps in between then run in compiled code).
    """

    def attach(self, execution: Execution) -> None:
        """Called once before the first step (the bus and ports exist)."""

    def step_commencing(self, k: int, t: float) -> None:
        """Called at t_k (s), before the algorithm's step k."""

    def next_step(self, k: int) -> int:
        """The first step index ≥ k at which :meth:`step_commencing` may act (called after
        the call for k − 1; default k: every step).

        Parameters
        ----------
        k : int
            The next communication point's index.
        """
        return k


@dataclass
class Manipulation:
    """The manipulations currently active on one variable.

    Attributes
    ----------
    override : float or None
        Value replacing the base value (``set``), or None.
    bias : float
        Constant added (sum of the ``bias`` events).
    ramps : list of (start, duration, amount)
        Ramps started at ``start`` (s) adding ``amount`` over ``duration`` (s).
    """

    override: float | None = None
    bias: float = 0.0
    ramps: list[tuple[float, float, float]] = field(default_factory=list)

    def apply_event(self, event: Event, t: float) -> None:
        """Add an event.

        Parameters
        ----------
        event : Event
            The event.
        t : float
            Communication point it takes effect at (s).
        """
        if event.action == "set":
            self.override = event.value
        elif event.action == "bias":
            self.bias += event.value
        elif event.action == "ramp":
            self.ramps.append((t, event.duration, event.value))
        else:  # reset
            self.override, self.bias, self.ramps = None, 0.0, []

    @property
    def active(self) -> bool:
        """True if anything changes the variable: an override, a non-zero bias or a ramp."""
        return self.override is not None or self.bias != 0.0 or bool(self.ramps)

    def ramping(self, t: float) -> bool:
        """True while a ramp is still changing at ``t`` (s)."""
        return any(t < start + duration for start, duration, _ in self.ramps)

    def value(self, base: float, t: float) -> float:
        """The manipulated value of a variable.

        Parameters
        ----------
        base : float
            The variable's own value (its source's, or its start value).
        t : float
            Time (s).
        """
        value = base if self.override is None else self.override
        value += self.bias
        for start, duration, amount in self.ramps:
            value += amount * min(max((t - start) / duration, 0.0), 1.0)
        return value


def event_step(event: Event, start_time: float, base_step: float) -> int:
    """Index k of the first communication point t_k = start + k·h at or after the event.

    Parameters
    ----------
    event : Event
        The event (its ``time``, s).
    start_time, base_step : float
        The time grid (s).
    """
    k = (event.time - start_time) / base_step
    nearest = round(k)
    # A time within rounding of a grid point is that point (as the in-process loop does).
    return int(nearest) if abs(k - nearest) < 1e-9 else int(k) + 1


class ScenarioEvents(Manipulator):
    """The scenario's ``[[events]]``: set, bias, ramp and reset of bus slots and connections.

    Attributes
    ----------
    applied : list of dict
        ``time_s``, ``event``, ``value`` of every event applied so far (for the summary).
    """

    def __init__(self) -> None:
        self.applied: list[dict] = []

    def attach(self, execution: Execution) -> None:
        scenario, bus = execution.scenario, execution.algorithm.bus
        self._events = list(scenario.events)
        self._steps = [event_step(e, scenario.start_time, scenario.base_step)
                       for e in self._events]
        self._next = 0
        self._never = scenario.n_steps + 1  # next_step when no event is left
        self._bus = bus
        self._algorithm = execution.algorithm
        self._ports = execution.algorithm.ports
        self._manipulations: dict[tuple[str, str], Manipulation] = {}
        # variable -> ("slot", bus slot) or ("connection", [(instance, input position)])
        self._targets: dict[tuple[str, str], tuple[str, object]] = {}
        self._ramping: list[int] = []
        connected = scenario.connected_inputs
        for event in self._events:
            key = event.variable
            if key in self._targets:
                continue
            self._manipulations[key] = Manipulation()
            var = scenario.instances[key[0]].variables[key[1]]
            if var.causality == "output":
                consumers = [c.target for c in scenario.connections if c.source == key]
            elif key in connected:
                consumers = [key]
            else:
                self._targets[key] = ("slot", bus.index[key])
                continue
            positions = [(target[0], self._ports[target[0]].in_names.index(target[1]))
                         for target in consumers]
            self._targets[key] = ("connection", positions)
        self._slot_manipulation = {target: self._manipulations[key]
                                   for key, (kind, target) in self._targets.items()
                                   if kind == "slot"}

    def next_step(self, k: int) -> int:
        if self._ramping:
            return k
        return max(k, self._steps[self._next]) if self._next < len(self._steps) else self._never

    def step_commencing(self, k: int, t: float) -> None:
        if not self._ramping and (self._next >= len(self._steps) or self._steps[self._next] > k):
            return
        bus = self._bus
        while self._next < len(self._steps) and self._steps[self._next] <= k:
            event = self._events[self._next]
            self._next += 1
            manipulation = self._manipulations[event.variable]
            manipulation.apply_event(event, t)
            kind, target = self._targets[event.variable]
            if kind == "slot":
                bus.values[target] = manipulation.value(bus.base[target], t)
                if manipulation.ramping(t) and target not in self._ramping:
                    self._ramping.append(target)
            else:
                for instance, position in target:
                    port = self._ports[instance]
                    faults = [(p, m) for p, m in port.faults if p != position]
                    if manipulation.active:
                        faults.append((position, manipulation))
                    self._algorithm.set_faults(port, faults)
            self.applied.append({"time_s": t, "event": event.label, "value": event.value})
        for slot in list(self._ramping):
            manipulation = self._slot_manipulation[slot]
            bus.values[slot] = manipulation.value(bus.base[slot], t)
            if not manipulation.ramping(t):
                self._ramping.remove(slot)


__all__ = ["Manipulation", "Manipulator", "ScenarioEvents", "event_step"]
