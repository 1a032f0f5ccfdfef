"""Resolve: a :class:`~.parse.ScenarioDocument` → a validated :class:`~.structure.Scenario`.

:func:`resolve_scenario` checks the document against the scenario schema
(``scenario.schema.json``) and against the model descriptions of its FMUs (found by the
injected FMU resolver): names, causality, variability, types, start values, steps and their
ratios, connections, events and what is recorded. Every problem is one :class:`UserError` line
that names the place (file and line, archive element, or ``--set`` argument) and what was
expected. Limits that exist are stated: a run has at most :data:`MAX_STEPS` base steps.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from types import MappingProxyType

from quadcosim.errors import UserError

from .fmu import FmuResolver, PathResolver, read_fmu
from .parse import ScenarioDocument, parse_toml, with_overrides
from .structure import (
    ALGORITHMS,
    Connection,
    Event,
    FmuDescription,
    Instance,
    ModelVariable,
    Recording,
    Scenario,
    event_parameters,
)

SCHEMA_PATH = Path(__file__).with_name("scenario.schema.json")
#: Relative tolerance when checking that a step or time is an integer multiple of another.
MULTIPLE_TOLERANCE = 1e-9
#: Largest number of base steps of one run (10¹⁰: 116 days at 1 ms). Recording streams to
#: disk, so memory does not limit a run's length; this bound keeps k·h exact in float64 and
#: a typing slip (stop_time = 1e12) from starting a run that would never end.
MAX_STEPS = 10**10


def _multiple_of(value: float, base: float) -> int | None:
    """Integer n ≥ 1 with n·base = value (to MULTIPLE_TOLERANCE), else None (also when the
    quotient overflows, a subnormal base say)."""
    quotient = value / base
    if not math.isfinite(quotient):
        return None
    n = round(quotient)
    if n < 1 or abs(n * base - value) > MULTIPLE_TOLERANCE * max(value, base):
        return None
    return n


def _non_finite(value, path: tuple = ()):
    """Field path of the first NaN or infinite float in ``value`` (tables, arrays), or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return path
    if isinstance(value, dict):
        for key, item in value.items():
            found = _non_finite(item, (*path, key))
            if found is not None:
                return found
    elif isinstance(value, list):
        for index, item in enumerate(value):
            found = _non_finite(item, (*path, index))
            if found is not None:
                return found
    return None


def _validate_schema(doc: ScenarioDocument) -> None:
    import jsonschema

    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    error = jsonschema.exceptions.best_match(validator.iter_errors(doc.data))
    if error is None:
        return
    path = tuple(error.absolute_path)
    message = error.message
    if error.validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        if allowed:
            message += f"; expected one of: {', '.join(allowed)}"
    if len(message) > 300:
        message = message[:297] + "..."
    where = doc.where(*path) if path else f"{doc.where()}: (top level)"
    raise UserError(f"{where}: {message}")


def _convert_parameter(var: ModelVariable, value, where: str):
    if var.type == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if var.type in ("Integer", "Enumeration") and isinstance(value, int) \
            and not isinstance(value, bool):
        low, high = var.integer_range
        if not low <= value < high:
            expected = "a 32-bit integer" if (low, high) == (-2**31, 2**31) else \
                f"an integer in [{low}, {high - 1}] ({var.fmi_type})"
            raise UserError(f"{where}: {var.name} is {var.type}, expected {expected}, "
                            f"got {value}")
        return value
    if var.type == "Boolean" and isinstance(value, bool):
        return value
    if var.type == "String" and isinstance(value, str):
        return value
    expected = {"Real": "a number", "Integer": "an integer", "Enumeration": "an integer",
                "Boolean": "true or false", "String": "a string"}.get(var.type)
    if expected is None:  # an FMI 3.0 type the master does not map (Float32, an array ...)
        raise UserError(f"{where}: {var.name} is {var.type}, which the master does not set "
                        f"(it sets Real/Float64, Integer, Boolean, String and Enumeration "
                        f"variables)")
    raise UserError(f"{where}: {var.name} is {var.type}, expected {expected}, got {value!r}")


def _split_variable(text: str) -> tuple[str, str | None]:
    instance, _, var = text.strip().partition(".")
    return instance, (var or None)


def _instance_parameters(doc: ScenarioDocument, name: str, spec: dict,
                         fmu: FmuDescription) -> dict:
    parameters = {}
    settable = [v.name for v in fmu.variables.values() if v.causality in ("parameter", "input")]
    for pname, value in spec.get("parameters", {}).items():
        where = doc.where("instances", name, "parameters", pname)
        var = fmu.variables.get(pname)
        if var is None:
            raise UserError(f"{where}: unknown parameter of {name} (parameters and inputs: "
                            f"{', '.join(settable)})")
        if var.causality not in ("parameter", "input") or var.variability == "constant":
            raise UserError(f"{where}: {name}.{pname} is a {var.variability} {var.causality}; "
                            f"only parameters and inputs can be set")
        parameters[pname] = _convert_parameter(var, value, where)
    return parameters


def _sampled_data(doc: ScenarioDocument, name: str, spec: dict, fmu: FmuDescription) -> bool:
    """From the FMU's SampledData annotation; a scenario flag may only agree with it."""
    declared = fmu.sample_period_parameter is not None
    if "sampled_data" not in spec:
        return declared
    given = bool(spec["sampled_data"])
    if declared and not given:
        raise UserError(f"{doc.where('instances', name, 'sampled_data')}: false contradicts "
                        f"the FMU, which declares itself a sampled-data controller (period "
                        f"parameter {fmu.sample_period_parameter!r}): {fmu.path}")
    return given


def _instance_step(doc: ScenarioDocument, name: str, spec: dict, fmu: FmuDescription,
                   parameters: dict) -> float | None:
    """The instance's own step: the scenario's, else its sample period, else the FMU's
    DefaultExperiment step (None: the base step)."""
    step = spec.get("step")
    period_name = fmu.sample_period_parameter
    if period_name is not None:
        period = parameters.get(period_name, fmu.variables[period_name].start)
        if step is None:
            return period
        if not isinstance(period, float) or period <= 0 or _multiple_of(period, step) is None:
            raise UserError(f"{doc.where('instances', name, 'step')}: step {step} s does not "
                            f"divide the FMU's {period_name} = {period} s (the controller "
                            f"samples at {period_name}; step it at that period or a divisor)")
        return float(step)
    if step is not None:
        return float(step)
    return fmu.default_step


def _resolve_connections(doc: ScenarioDocument, instances: dict[str, Instance]
                         ) -> list[Connection]:
    connections: list[Connection] = []
    targets: dict[tuple[str, str], str] = {}
    for index, text in enumerate(doc.data.get("connections", [])):
        where = f"{doc.where('connections', index)} {text.strip()!r}"
        left, right = (part.strip() for part in text.split("->"))
        (src_inst, src_var), (dst_inst, dst_var) = _split_variable(left), _split_variable(right)
        for name in (src_inst, dst_inst):
            if name not in instances:
                raise UserError(f"{where}: unknown instance {name!r} "
                                f"(instances: {', '.join(instances)})")
        src, dst = instances[src_inst], instances[dst_inst]
        if (src_var is None) != (dst_var is None):
            raise UserError(f"{where}: expected 'inst.var -> inst.var' or 'inst -> inst'")
        if src_var is None:
            inputs = set(dst.fmu.names("input"))
            pairs = [(name, name) for name in src.fmu.names("output") if name in inputs]
            if not pairs:
                raise UserError(f"{where}: {src_inst} has no output with the name of an input "
                                f"of {dst_inst}")
        else:
            pairs = [(src_var, dst_var)]
        for out_name, in_name in pairs:
            _check_endpoint(src, out_name, "output", where)
            _check_endpoint(dst, in_name, "input", where)
            kinds = (src.variables[out_name].type, dst.variables[in_name].type)
            if kinds != ("Real", "Real"):
                raise UserError(f"{where}: only Real connections are supported, got "
                                f"{kinds[0]} -> {kinds[1]}")
            target = (dst_inst, in_name)
            if target in targets:
                raise UserError(f"{where}: input {dst_inst}.{in_name} is already connected by "
                                f"{targets[target]}")
            targets[target] = text.strip()
            connections.append(Connection((src_inst, out_name), target))
    return connections


def _check_endpoint(instance: Instance, name: str, causality: str, where: str) -> None:
    valid = instance.fmu.names(causality)
    var = instance.variables.get(name)
    if var is None:
        raise UserError(f"{where}: unknown variable {instance.name}.{name} (valid "
                        f"{causality}s of {instance.name}: {', '.join(valid)})")
    if var.causality != causality:
        role = "source" if causality == "output" else "destination"
        raise UserError(f"{where}: {role} {instance.name}.{name} is an {var.causality}, expected "
                        f"an {causality} ({causality}s of {instance.name}: {', '.join(valid)})")


def _resolve_events(doc: ScenarioDocument, instances: dict[str, Instance],
                    connections: list[Connection], start_time: float) -> list[Event]:
    events = []
    for index, spec in enumerate(doc.data.get("events", [])):
        where = doc.where("events", index)
        inst_name, var_name = _split_variable(spec["variable"])
        if inst_name not in instances:
            raise UserError(f"{where}.variable: unknown instance {inst_name!r} "
                            f"(instances: {', '.join(instances)})")
        inst = instances[inst_name]
        var = inst.variables.get(var_name)
        if var is None or var.type != "Real":
            valid = [v.name for v in inst.variables.values() if v.type == "Real" and (
                v.causality in ("input", "output") or v.variability == "tunable")]
            raise UserError(f"{where}.variable: {spec['variable']!r} is not a Real variable of "
                            f"{inst_name} (Real inputs, outputs and tunable parameters: "
                            f"{', '.join(valid)})")
        if var.causality == "parameter" and var.variability != "tunable":
            raise UserError(f"{where}.variable: {spec['variable']} is a {var.variability} "
                            f"parameter; only tunable parameters can change during a run")
        if var.causality not in ("input", "output", "parameter"):
            raise UserError(f"{where}.variable: {spec['variable']} is a {var.causality} "
                            f"variable; expected an input, an output or a tunable parameter")
        if var.causality == "output" and not any(c.source == (inst_name, var_name)
                                                 for c in connections):
            raise UserError(f"{where}.variable: output {spec['variable']} is not connected, so "
                            f"manipulating it changes nothing")
        t = float(spec["time"])
        if t < start_time:  # an event after the stop time never happens (a shortened run)
            raise UserError(f"{where}.time: {t} s is before start_time = {start_time} s")
        events.append(Event(t, (inst_name, var_name), spec["action"],
                            float(spec.get("value", 0.0)), float(spec.get("duration", 0.0)),
                            spec.get("label") or
                            f"events[{index}] {spec['action']} {spec['variable']}"))
    events.sort(key=lambda e: e.time)
    return events


def _recordable(instances: dict[str, Instance], connected: dict,
                changed_parameters: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Outputs, unconnected Real inputs and the tunable parameters that events change (the
    master's own signals), in this order."""
    recordable: list[tuple[str, str]] = []
    for inst in instances.values():
        recordable += [(inst.name, v.name) for v in inst.variables.values()
                       if v.type == "Real" and v.causality == "output"]
    for inst in instances.values():
        recordable += [(inst.name, v.name) for v in inst.variables.values()
                       if v.type == "Real" and v.causality == "input"
                       and (inst.name, v.name) not in connected]
    return recordable + [p for p in changed_parameters if p not in recordable]


def _resolve_record(doc: ScenarioDocument, instances: dict[str, Instance], connected: dict,
                    recordable: list[tuple[str, str]]) -> list[tuple[str, str]]:
    patterns = doc.data.get("record", {}).get("variables")
    if patterns is None:
        return recordable
    chosen: list[tuple[str, str]] = []
    for index, pattern in enumerate(patterns):
        where = doc.where("record", "variables", index)
        inst_name, var = _split_variable(pattern)
        if inst_name not in instances:
            raise UserError(f"{where} {pattern!r}: unknown instance {inst_name!r} "
                            f"(instances: {', '.join(instances)})")
        if var in (None, "*"):
            matches = [rv for rv in recordable if rv[0] == inst_name]
        else:
            matches = [(inst_name, var)] if (inst_name, var) in recordable else []
            if not matches:
                valid = [n for i, n in recordable if i == inst_name]
                hint = (f"; it is a connected input, record its source "
                        f"{'.'.join(connected[(inst_name, var)])}"
                        if (inst_name, var) in connected else "")
                raise UserError(f"{where} {pattern!r}: not a recordable variable{hint} "
                                f"(recordable of {inst_name}: {', '.join(valid)})")
        chosen += [m for m in matches if m not in chosen]
    return chosen


def resolve_scenario(document: ScenarioDocument, overrides: Sequence[str] = (),
                     fmu_resolver: FmuResolver | None = None,
                     algorithm: str | None = None) -> Scenario:
    """Validate a scenario document and resolve it against its FMUs.

    Parameters
    ----------
    document : ScenarioDocument
        From :func:`~.parse.parse_toml`, an SSP import, or data built in memory.
    overrides : sequence of str
        ``inst.var=value`` (a parameter or an unconnected input's start value) or
        ``field=value`` (a top-level field such as ``stop_time``), applied first.
    fmu_resolver : FmuResolver, optional
        Finds each instance's ``.fmu`` file; default :class:`~.fmu.PathResolver`.
    algorithm : str, optional
        ``gauss-seidel`` or ``jacobi``, overriding the document's ``algorithm``.

    Returns
    -------
    Scenario

    Raises
    ------
    UserError
        One line naming the place of the problem and what was expected.
    """
    doc = with_overrides(document, overrides)
    if algorithm is not None:
        if algorithm not in ALGORITHMS:
            raise UserError(f"--algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
        doc.data["algorithm"] = algorithm
    bad = _non_finite(doc.data)
    if bad is not None:
        raise UserError(f"{doc.where(*bad)}: expected a finite number, got "
                        f"{_value_at(doc.data, bad)!r}")
    _validate_schema(doc)
    resolver = fmu_resolver or PathResolver()
    data = doc.data

    described: dict[Path, FmuDescription] = {}  # one reading per FMU file
    instances: dict[str, Instance] = {}
    own_steps: dict[str, float | None] = {}
    for name, spec in data["instances"].items():
        where = doc.where("instances", name, "fmu")
        found = resolver(spec["fmu"], doc.base_dir, where)
        if isinstance(found, FmuDescription):  # a resolver may describe a model itself
            fmu = found
        else:
            if found not in described:
                described[found] = read_fmu(found, where)
            fmu = described[found]
        parameters = _instance_parameters(doc, name, spec, fmu)
        sampled = _sampled_data(doc, name, spec, fmu)
        own_steps[name] = _instance_step(doc, name, spec, fmu, parameters)
        instances[name] = Instance(name, fmu, 0.0, 0, sampled, MappingProxyType(parameters))

    known = [s for s in own_steps.values() if s is not None]
    base_step = data.get("step", min(known, default=None))
    if base_step is None:
        raise UserError(f"{doc.where('step')}: no instance has a step, a sample period or a "
                        f"default step; give the base step 'step' (s)")
    base_step = float(base_step)
    start_time = float(data.get("start_time", 0.0))
    stop_time = float(data["stop_time"])
    if stop_time <= start_time:
        raise UserError(f"{doc.where('stop_time')}: expected stop_time > start_time = "
                        f"{start_time} s")
    steps = (stop_time - start_time) / base_step  # inf for a subnormal step
    if not (math.isfinite(steps) and round(steps) <= MAX_STEPS):
        raise UserError(f"{doc.where('stop_time')}: the run has {steps:.3g} base steps of "
                        f"{base_step:g} s, more than the limit of {MAX_STEPS:.0e}; shorten "
                        f"stop_time or lengthen step")
    for name, inst in list(instances.items()):
        step = own_steps[name] if own_steps[name] is not None else base_step
        ratio = _multiple_of(step, base_step)
        if ratio is None:
            raise UserError(f"{doc.where('instances', name, 'step')}: step {step} s of {name} "
                            f"is not an integer multiple of the base step {base_step} s")
        instances[name] = Instance(name, inst.fmu, float(step), ratio, inst.sampled_data,
                                   inst.parameters)

    n_steps = _multiple_of(stop_time - start_time, base_step)
    if n_steps is None:
        raise UserError(f"{doc.where('stop_time')}: the run length {stop_time - start_time} s "
                        f"is not an integer multiple of the base step {base_step} s")
    for inst in instances.values():
        if n_steps % inst.ratio:
            raise UserError(f"{doc.where('instances', inst.name, 'step')}: the run length "
                            f"{stop_time - start_time:g} s is not an integer multiple of the "
                            f"step {inst.step:g} s of {inst.name}")

    connections = _resolve_connections(doc, instances)
    connected = {c.target: c.source for c in connections}
    for inst in instances.values():
        for var in inst.variables.values():
            if var.causality == "input" and (inst.name, var.name) not in connected \
                    and var.start is None and var.name not in inst.parameters:
                raise UserError(f"{doc.where('instances', inst.name)}: input {var.name} is not "
                                f"connected and has no start value; connect it or give "
                                f"instances.{inst.name}.parameters.{var.name}")

    order = data.get("order")
    if order is not None and sorted(order) != sorted(instances):
        raise UserError(f"{doc.where('order')}: expected every instance exactly once "
                        f"({', '.join(instances)}), got {', '.join(order)}")

    events = _resolve_events(doc, instances, connections, start_time)

    record = data.get("record", {})
    interval = float(record.get("interval", base_step))
    record_every = _multiple_of(interval, base_step)
    if record_every is None or n_steps % record_every:
        raise UserError(f"{doc.where('record', 'interval')}: {interval} s is not an integer "
                        f"multiple of the base step {base_step} s that divides the run length")
    recordable = _recordable(instances, connected, event_parameters(instances, events))
    recording = Recording(tuple(_resolve_record(doc, instances, connected, recordable)),
                          record_every, record.get("format", "csv"),
                          bool(record.get("plots", True)),
                          None if "html" not in record else bool(record["html"]))

    options = {key: MappingProxyType(dict(data[key])) for key in ("metrics",) if key in data}
    return Scenario(
        origin=doc.origin, name=data.get("name", doc.origin.stem),
        description=data.get("description", ""), start_time=start_time, stop_time=stop_time,
        base_step=base_step, n_steps=n_steps,
        algorithm=data.get("algorithm", "gauss-seidel"),
        order=tuple(order) if order is not None else None,
        instances=MappingProxyType(instances), connections=tuple(connections),
        events=tuple(events), recording=recording,
        out=Path(data["out"]) if "out" in data else None,
        options=MappingProxyType(options), overrides=tuple(str(o) for o in overrides))


def _value_at(data, path):
    for part in path:
        data = data[part]
    return data


def load_scenario(path: str | Path, overrides: Sequence[str] = (),
                  algorithm: str | None = None,
                  fmu_resolver: FmuResolver | None = None) -> Scenario:
    """Parse and resolve a TOML scenario file (``docs/scenarios.md``).

    Parameters
    ----------
    path : str or Path
        The scenario file.
    overrides, algorithm, fmu_resolver
        As for :func:`resolve_scenario`.

    Returns
    -------
    Scenario
    """
    return resolve_scenario(parse_toml(path), overrides, fmu_resolver, algorithm)


__all__ = ["MAX_STEPS", "MULTIPLE_TOLERANCE", "load_scenario", "resolve_scenario"]
