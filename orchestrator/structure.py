"""The system structure: a resolved scenario as frozen, typed data (libcosim's system_structure).

Nothing here reads a file or runs an FMU. :mod:`.parse` turns a file into plain data,
:mod:`.resolve` checks that data against the FMUs' model descriptions and builds these
objects, and the execution (:mod:`.execution`) steps what they describe. Every object is
immutable: a scenario that passed :func:`~quadcosim.orchestrator.resolve.resolve_scenario`
stays valid.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from quadcosim.places import results_root

#: The master algorithms (docs/scenarios.md): Gauss–Seidel in an order, or Jacobi.
ALGORITHMS = ("gauss-seidel", "jacobi")
#: Event actions (see :mod:`.manipulators`).
EVENT_ACTIONS = ("set", "bias", "ramp", "reset")

Value = float | int | bool | str

#: The FMI versions the master hosts (co-simulation FMUs of either, mixed in one scenario).
FMI_VERSIONS = ("2.0", "3.0")
#: The master's type of each FMI 3.0 scalar type it can set: Float64 is ``Real`` (the only
#: type on the bus, connected and recorded), the eight integer types are ``Integer``. An FMI
#: 3.0 type not listed here (Float32, Binary, Clock) keeps its own name, as does an array
#: variable (``Float64 array``): the master never sets, connects or records those.
FMI3_TYPES = {"Float64": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
              "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
              "UInt64": "Integer", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Enumeration"}
#: The values an integer variable can take, [low, high): FMI 2.0's Integer and Enumeration
#: are 32-bit (the key ``Integer``); FMI 3.0 names the width of each integer type, and its
#: enumerations are 64-bit (set with fmi3SetInt64).
INTEGER_RANGES = {"Integer": (-2**31, 2**31), "Int8": (-2**7, 2**7), "UInt8": (0, 2**8),
                  "Int16": (-2**15, 2**15), "UInt16": (0, 2**16), "Int32": (-2**31, 2**31),
                  "UInt32": (0, 2**32), "Int64": (-2**63, 2**63), "UInt64": (0, 2**64),
                  "Enumeration": (-2**63, 2**63)}


@dataclass(frozen=True)
class ModelVariable:
    """One scalar variable of an FMU, as its model description declares it.

    Attributes
    ----------
    name : str
        Variable name in the FMU.
    value_reference : int
        FMI value reference.
    type : str
        The master's type: ``Real``, ``Integer``, ``Boolean``, ``String`` or
        ``Enumeration`` (an FMI 3.0 type maps onto these by :data:`FMI3_TYPES`; one that
        does not keeps its own name and is left alone).
    causality, variability : str
        FMI causality (FMI 3.0 adds ``independent`` and ``structuralParameter``) and
        variability.
    start : float, int, bool, str or None
        Start value, converted to the Python type.
    unit : str or None
        Declared unit (of the variable or of its declared type).
    fmi_type : str or None
        The type as the model description names it (FMI 3.0: ``Float64``, ``Int16``,
        ``Enumeration`` …; it chooses the fmi3Set function), None when it is ``type``
        (FMI 2.0, and models that are not FMUs).
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    start: Value | None
    unit: str | None
    fmi_type: str | None = None

    @property
    def integer_range(self) -> tuple[int, int]:
        """[low, high) of an ``Integer`` or ``Enumeration`` variable's values
        (:data:`INTEGER_RANGES`)."""
        return INTEGER_RANGES.get(self.fmi_type or "Integer", INTEGER_RANGES["Integer"])


@dataclass(frozen=True)
class FmuDescription:
    """What the master needs to know of one FMU file (read by :func:`.fmu.read_fmu`).

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    guid : str
        ``guid`` of its model description (checked again at instantiation).
    model_name : str
        ``modelName``.
    model_identifier : str
        Co-simulation ``modelIdentifier`` (the binary's name).
    variables : mapping of str to ModelVariable
        Every scalar variable by name, in model-description order.
    default_step : float or None
        ``DefaultExperiment/@stepSize`` (s), the step its author recommends.
    sample_period_parameter : str or None
        For a sampled-data controller, the parameter holding its sample period, from the
        annotation ``<Tool name="quadcosim"><SampledData periodParameter="…"/></Tool>``
        (docs/scenarios.md); None for any other FMU.
    units : mapping of str to mapping
        ``UnitDefinitions``: unit name → its SI base-unit exponents (``kg``, ``m``, ``s``,
        ``A``, ``K``, ``mol``, ``cd``, ``rad``) and ``factor``, ``offset`` where declared.
    fmi_version : str
        ``"2.0"`` or ``"3.0"`` (:data:`FMI_VERSIONS`): which FMI the instances are run
        through (:class:`~.slave.Slave` picks its FMI 2.0 or 3.0 form by it); ``guid`` is
        FMI 3.0's ``instantiationToken``.
    """

    path: Path
    guid: str
    model_name: str
    model_identifier: str
    variables: Mapping[str, ModelVariable]
    default_step: float | None = None
    sample_period_parameter: str | None = None
    units: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    fmi_version: str = "2.0"

    def names(self, causality: str) -> tuple[str, ...]:
        """Names of the variables with ``causality`` (``input``, ``output``, ``parameter``)."""
        return tuple(v.name for v in self.variables.values() if v.causality == causality)


@dataclass(frozen=True)
class Instance:
    """One FMU instance of a scenario.

    Attributes
    ----------
    name : str
        Instance name (the prefix of its columns, e.g. ``plant``).
    fmu : FmuDescription
        Its FMU.
    step : float
        Communication step (s).
    ratio : int
        ``step`` / base step.
    sampled_data : bool
        True for a digital controller whose doStep(t, h) uses the inputs at t and whose
        outputs then hold over [t, t + h); False for a model whose outputs after doStep(t, h)
        belong to t + h.
    parameters : mapping of str to value
        Start values set before initialisation (parameters and unconnected inputs).
    """

    name: str
    fmu: FmuDescription
    step: float
    ratio: int
    sampled_data: bool
    parameters: Mapping[str, Value]

    @property
    def variables(self) -> Mapping[str, ModelVariable]:
        """The FMU's model variables by name (the same for every instance of the FMU)."""
        return self.fmu.variables

    def value(self, name: str) -> Value | None:
        """The value a variable starts with in this instance: the scenario's, else the FMU's."""
        return self.parameters.get(name, self.fmu.variables[name].start)


@dataclass(frozen=True)
class Connection:
    """An output feeding an input.

    Attributes
    ----------
    source : (str, str)
        Instance and output.
    target : (str, str)
        Instance and input.
    """

    source: tuple[str, str]
    target: tuple[str, str]

    def __str__(self) -> str:
        return f"{'.'.join(self.source)} -> {'.'.join(self.target)}"


@dataclass(frozen=True)
class Event:
    """One manipulation at ``time`` (s) of ``variable`` (instance, name); see manipulators.py.

    Attributes
    ----------
    time : float
        Instant (s); the event acts from the first communication point at or after it.
    variable : (str, str)
        Instance and variable.
    action : str
        One of :data:`EVENT_ACTIONS`.
    value : float
        Value set or added (the variable's unit).
    duration : float
        Length of a ramp (s).
    label : str
        Where it was defined, for logs and the summary.
    """

    time: float
    variable: tuple[str, str]
    action: str
    value: float = 0.0
    duration: float = 0.0
    label: str = ""


@dataclass(frozen=True)
class Recording:
    """What is recorded: which variables, how often, in which format.

    Attributes
    ----------
    variables : tuple of (str, str)
        Recorded (instance, variable) pairs, in column order (after ``time``).
    every : int
        A row every ``every`` base steps.
    format : str
        ``csv`` or ``parquet``.
    plots : bool
        Whether the application's figures are drawn.
    html : bool or None
        Whether the application's interactive page is written; None: as ``plots``.
    """

    variables: tuple[tuple[str, str], ...]
    every: int = 1
    format: str = "csv"
    plots: bool = True
    html: bool | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """``time`` and one ``instance.variable`` name per recorded variable."""
        return ("time", *(".".join(v) for v in self.variables))


def event_parameters(instances: Mapping[str, Instance],
                     events: Sequence[Event]) -> list[tuple[str, str]]:
    """The (instance, parameter) pairs that events change, in the events' order: with the
    unconnected Real inputs, the signals the master itself owns (on the bus, recordable).

    Parameters
    ----------
    instances : mapping of str to Instance
    events : sequence of Event
    """
    return [e.variable for e in events
            if instances[e.variable[0]].variables[e.variable[1]].causality == "parameter"]


@dataclass(frozen=True)
class Scenario:
    """A resolved, validated scenario (times in s).

    Attributes
    ----------
    origin : Path
        Where it came from (a TOML file, an SSP archive, or a name for data built in memory);
        the default output folder and messages use it.
    name, description : str
        Run name (default output folder ``results/<name>/``) and a sentence.
    start_time, stop_time, base_step : float
        The time grid t_k = start_time + k·base_step, k = 0 … n_steps.
    n_steps : int
        Number of base steps.
    algorithm : str
        One of :data:`ALGORITHMS`.
    order : tuple of str or None
        A Gauss–Seidel order given by the scenario (None: derived from the connections).
    instances : mapping of str to Instance
    connections : tuple of Connection
    events : tuple of Event
        Sorted by time.
    recording : Recording
    out : Path or None
        Output folder given by the scenario.
    options : mapping of str to mapping
        Tables the generic master does not interpret (``metrics``: read by the application's
        observers, quadcosim.paper).
    overrides : tuple of str
        The ``--set`` overrides it was resolved with.
    """

    origin: Path
    name: str
    description: str
    start_time: float
    stop_time: float
    base_step: float
    n_steps: int
    algorithm: str
    order: tuple[str, ...] | None
    instances: Mapping[str, Instance]
    connections: tuple[Connection, ...]
    events: tuple[Event, ...]
    recording: Recording
    out: Path | None = None
    options: Mapping[str, Mapping] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()

    @cached_property
    def connected_inputs(self) -> Mapping[tuple[str, str], tuple[str, str]]:
        """Target (instance, input) → source (instance, output)."""
        return {c.target: c.source for c in self.connections}

    def time_at(self, k: int) -> float:
        """t_k (s), computed exactly as the execution does."""
        return self.start_time + k * self.base_step

    def output_folder(self, out: str | Path | None = None) -> Path:
        """The run's output folder: ``out`` if given, else the scenario's ``out``, else
        ``<name>/`` in :func:`quadcosim.places.results_root` (``results/`` of a project
        folder, else the user's data folder).

        Parameters
        ----------
        out : str or Path, optional
            The folder the caller asks for (``--out``).
        """
        return Path(out) if out is not None else (self.out or results_root() / self.name)


__all__ = ["ALGORITHMS", "EVENT_ACTIONS", "FMI3_TYPES", "FMI_VERSIONS", "INTEGER_RANGES",
           "Connection", "Event", "FmuDescription", "Instance", "event_parameters",
           "ModelVariable", "Recording", "Scenario", "Value"]
