"""Events: libcosim's manipulators — what the master changes during a run.

An event at time t (s) acts on one Real variable from the step that starts at the first
communication point ≥ t. Actions:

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
  value it delivers (to that input, or to every input the output feeds) — a sensor fault.
  The recorded output itself stays the true value.

A lost rotor in the plant's rotor mode is a ``set`` of ``plant.rotor_efficiency_N`` to 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .scenario import EventSpec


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

    def apply_event(self, event: EventSpec, t: float) -> None:
        """Add ``event`` taking effect at communication point ``t`` (s)."""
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
        return self.override is not None or self.bias != 0.0 or bool(self.ramps)

    def ramping(self, t: float) -> bool:
        """True while a ramp is still changing at ``t`` (s)."""
        return any(t < start + duration for start, duration, _ in self.ramps)

    def value(self, base: float, t: float) -> float:
        """The manipulated value at ``t`` (s) of a variable whose own value is ``base``."""
        value = base if self.override is None else self.override
        value += self.bias
        for start, duration, amount in self.ramps:
            value += amount * min(max((t - start) / duration, 0.0), 1.0)
        return value


def event_step(event: EventSpec, start_time: float, base_step: float) -> int:
    """Index k of the first communication point t_k = start + k·h at or after the event."""
    k = (event.time - start_time) / base_step
    nearest = round(k)
    # A time within rounding of a grid point is that point (as the in-process loop does).
    return int(nearest) if abs(k - nearest) < 1e-9 else int(k) + 1


__all__ = ["Manipulation", "event_step"]
