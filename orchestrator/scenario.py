"""Scenario: *what* is co-simulated (libcosim's system structure and execution configuration).

A scenario file (TOML, format in ``docs/scenarios.md``, schema in ``scenario.schema.json``)
names the FMU instances and their parameters, the connections, each instance's
communication step, start and stop time, the master algorithm, the events and what is
recorded. :func:`load_scenario` parses it, merges ``extends``, applies ``--set`` overrides,
validates it against the schema and against the FMUs' model descriptions (read with
``fmpy.read_model_description``: names, causality, variability, types, start values, units),
and returns a fully resolved :class:`Scenario`. Every problem is a :class:`UserError` with one
line that names the file and the field or line.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.errors import UserError

SCHEMA_PATH = Path(__file__).with_name("scenario.schema.json")
PROJECT_FMUS = ("QuadrotorPlant", "ESSPCController", "HinfAttitudeController", "WindDisturbance")
ALGORITHMS = ("gauss-seidel", "jacobi")
EVENT_ACTIONS = ("set", "bias", "ramp", "reset")
# Relative tolerance when checking that a step or time is an integer multiple of the base step.
MULTIPLE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU, from its model description.

    Attributes
    ----------
    name : str
        Variable name in the FMU.
    value_reference : int
        FMI value reference.
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``.
    causality, variability : str
        FMI 2.0 causality and variability.
    start : float, int, bool, str or None
        Start value from the model description, converted to the Python type.
    unit : str or None
        Declared unit.
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    start: float | int | bool | str | None
    unit: str | None


@dataclass
class Instance:
    """One FMU instance of a scenario.

    Attributes
    ----------
    name : str
        Instance name (the prefix of its columns, e.g. ``plant``).
    fmu_path : Path
        The .fmu file.
    model_description : fmpy.model_description.ModelDescription
        As read from the FMU.
    variables : dict of str to Variable
        Every scalar variable by name.
    step : float
        Communication step (s).
    ratio : int
        ``step`` / base step.
    sampled_data : bool
        True for a digital controller whose doStep(t, h) uses the inputs at t and whose
        outputs then hold over [t, t + h); False for a model whose outputs after doStep(t, h)
        belong to t + h.
    parameters : dict
        Start values set before initialisation (parameters and unconnected inputs).
    """

    name: str
    fmu_path: Path
    model_description: object
    variables: dict[str, Variable]
    step: float
    ratio: int
    sampled_data: bool
    parameters: dict[str, float | int | bool | str]

    def names(self, causality: str) -> list[str]:
        """Names of the variables with ``causality`` (``input``, ``output``, ``parameter``)."""
        return [v.name for v in self.variables.values() if v.causality == causality]


@dataclass(frozen=True)
class Connection:
    """``source`` output feeds ``target`` input; both are (instance, variable) pairs."""

    source: tuple[str, str]
    target: tuple[str, str]

    def __str__(self) -> str:
        return f"{'.'.join(self.source)} -> {'.'.join(self.target)}"


@dataclass(frozen=True)
class EventSpec:
    """One manipulation at ``time`` (s) of ``variable`` (``instance.name``); see events.py."""

    time: float
    variable: tuple[str, str]
    action: str
    value: float = 0.0
    duration: float = 0.0
    label: str = ""


@dataclass
class Scenario:
    """A resolved, validated scenario (times in s)."""

    path: Path
    name: str
    description: str
    start_time: float
    stop_time: float
    base_step: float
    n_steps: int
    algorithm: str
    order: list[str] | None
    instances: dict[str, Instance]
    connections: list[Connection]
    events: list[EventSpec]
    record_variables: list[tuple[str, str]]
    record_every: int
    record_format: str
    plots: bool
    out: Path | None
    metrics: dict
    overrides: list[str] = field(default_factory=list)

    @property
    def connected_inputs(self) -> dict[tuple[str, str], tuple[str, str]]:
        """Target (instance, input) → source (instance, output)."""
        return {c.target: c.source for c in self.connections}


# --------------------------------------------------------------------------- file level

class _Source:
    """A scenario file's text, for error messages that name the file and the line."""

    def __init__(self, path: Path, text: str):
        self.path, self.text = path, text

    def line_of(self, needle: str, start_line: int = 1) -> int | None:
        """1-based number of the first line at or after ``start_line`` containing ``needle``."""
        for number, line in enumerate(self.text.splitlines(), 1):
            if number >= start_line and needle in line.split("#", 1)[0]:
                return number
        return None

    def line_of_field(self, path: tuple) -> int | None:
        """Best-effort line of a field given as a JSON path, e.g. ('instances', 'plant', 'step').

        Each key is searched from the line where the previous one was found; an integer is
        the n-th ``[[key]]`` table of the array named by the previous key.
        """
        lines = [text.split("#", 1)[0] for text in self.text.splitlines()]
        line, found, key = 1, None, None
        for part in path:
            if isinstance(part, int):
                table_line = self._nth_array_table(key, part) if key else None
                if table_line is not None:
                    line = found = table_line
                continue
            key = part
            pattern = re.compile(rf"(^|[\s\[.{{,\"]){re.escape(part)}\"?\s*(=|\]|\.)")
            hit = next((n for n, text in enumerate(lines, 1)
                        if n >= line and pattern.search(text)), None)
            if hit is None:
                return found
            line = found = hit
        return found

    def _nth_array_table(self, key: str, index: int) -> int | None:
        count = -1
        for number, text in enumerate(self.text.splitlines(), 1):
            if re.match(rf"\s*\[\[\s*{re.escape(key)}\s*\]\]", text):
                count += 1
                if count == index:
                    return number
        return None

    def where(self, line: int | None) -> str:
        return f"{self.path}:{line}" if line else f"{self.path}"


def read_toml_file(path: Path, what: str = "scenario") -> tuple[dict, str]:
    """Table and text of a TOML file (a ``what`` file: scenario, campaign ...), or a one-line
    UserError naming the file, and the line of a syntax error."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: {what} file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the {what} file ({exc})") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        # tomllib's message ends with "(at line L, column C)".
        match = re.search(r"at line (\d+)", str(exc))
        where = f"{path}:{match.group(1)}" if match else str(path)
        raise UserError(f"{where}: TOML syntax error: {exc}") from None


def _read_toml(path: Path) -> tuple[dict, _Source]:
    data, text = read_toml_file(path)
    return data, _Source(path, text)


def _deep_merge(base: dict, override: dict) -> dict:
    """Tables are merged key by key; arrays and scalars in ``override`` replace ``base``'s."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _read_with_extends(path: Path, chain: tuple[Path, ...] = ()) -> tuple[dict, list[_Source]]:
    """The scenario with its ``extends`` chain merged; sources child first."""
    path = path.resolve() if chain else path
    if path.resolve() in {p.resolve() for p in chain}:
        raise UserError(f"{chain[-1]}: extends: circular reference to {path}")
    data, source = _read_toml(path)
    parent_name = data.pop("extends", None)
    if parent_name is None:
        return data, [source]
    if not isinstance(parent_name, str):
        raise UserError(f"{source.where(source.line_of('extends'))}: extends: expected a file "
                        f"name (string), got {parent_name!r}")
    parent_path = (path.parent / parent_name)
    if not parent_path.is_file():
        raise UserError(f"{source.where(source.line_of('extends'))}: extends: file not found: "
                        f"{parent_path}")
    parent, parent_sources = _read_with_extends(parent_path, chain + (path,))
    return _deep_merge(parent, data), [source, *parent_sources]


def merged_scenario_data(path: str | Path) -> dict:
    """A scenario file's table with its ``extends`` chain merged (the rule of
    docs/scenarios.md), before overrides, validation and resolution: for tools that build
    scenarios from a file (campaigns)."""
    return _read_with_extends(Path(path))[0]


def _parse_literal(text: str):
    """A --set value as TOML would read it (number, boolean, quoted string), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _apply_overrides(data: dict, overrides: list[str]) -> None:
    """``inst.var=value`` sets a parameter; ``key=value`` sets a top-level field."""
    for item in overrides:
        name, sep, value_text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UserError(f"--set {item!r}: expected inst.var=value or field=value")
        value = _parse_literal(value_text.strip())
        if "." in name:
            instance, var = name.split(".", 1)
            instances = data.get("instances", {})
            if instance not in instances:
                raise UserError(f"--set {item!r}: unknown instance {instance!r} "
                                f"(instances: {', '.join(instances) or 'none'})")
            instances[instance].setdefault("parameters", {})[var] = value
        else:
            data[name] = value


def _validate_schema(data: dict, sources: list[_Source]) -> None:
    import jsonschema

    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    error = jsonschema.exceptions.best_match(validator.iter_errors(data))
    if error is None:
        return
    path = tuple(error.absolute_path)
    field_name = _field_name(path) or "(top level)"
    message = error.message
    if error.validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        if allowed:
            message += f"; expected one of: {', '.join(allowed)}"
    if len(message) > 300:
        message = message[:297] + "..."
    raise UserError(f"{_where(sources, path)}: {field_name}: {message}")


def _field_name(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _where(sources: list[_Source], path: tuple) -> str:
    """``file:line`` of the first file in the extends chain that holds the field."""
    for source in sources:
        line = source.line_of_field(path) if path else None
        if line:
            return source.where(line)
    return str(sources[0].path)


# --------------------------------------------------------------------------- FMUs

def _repository_root() -> Path:
    import quadcosim

    root = Path(quadcosim.__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").is_file() else Path.cwd()


def project_fmu_dir() -> Path:
    """Where the project's own FMUs are built: ``build/fmus/`` in the repository."""
    return _repository_root() / "build" / "fmus"


def _resolve_fmu(spec: str, base_dir: Path, where: str) -> Path:
    """The .fmu file of an instance; the project's own FMUs are built (hash-cached) on the way."""
    if spec in PROJECT_FMUS:
        try:
            from quadcosim.fmus.build import build_all
        except ImportError as exc:
            raise UserError(f"{where}: project FMU {spec!r} needs quadcosim.fmus.build, which "
                            f"is not available ({exc})") from None
        built = build_all(out_dir=project_fmu_dir(), force=False)
        path = Path(built.get(spec, project_fmu_dir() / f"{spec}.fmu"))
    else:
        path = Path(spec)
        if not path.is_absolute():
            path = base_dir / path
    if not path.is_file():
        hint = "" if spec.endswith(".fmu") else (
            f"; a project FMU is one of {', '.join(PROJECT_FMUS)}")
        raise UserError(f"{where}: FMU file not found: {path}{hint}")
    return path


def _start_value(variable) -> float | int | bool | str | None:
    start = variable.start
    if start is None:
        return None
    if variable.type == "Real":
        return float(start)
    if variable.type in ("Integer", "Enumeration"):
        return int(start)
    if variable.type == "Boolean":
        return start if isinstance(start, bool) else str(start).lower() in ("true", "1")
    return str(start)


def read_fmu(path: Path, where: str):
    """Model description and variables of an FMI 2.0 co-simulation FMU, or a UserError."""
    from fmpy import read_model_description

    try:
        md = read_model_description(str(path), validate=False)
    except zipfile.BadZipFile:
        raise UserError(f"{where}: not an FMU (not a zip archive): {path}") from None
    except KeyError:
        raise UserError(f"{where}: not an FMU (no modelDescription.xml): {path}") from None
    except Exception as exc:  # lxml and fmpy raise many types for a broken description
        message = " ".join(str(exc).split())
        raise UserError(f"{where}: not a valid FMU ({message}): {path}") from None
    if not str(md.fmiVersion).startswith("2."):
        raise UserError(f"{where}: FMI version {md.fmiVersion} is not supported (expected 2.0): "
                        f"{path}")
    if md.coSimulation is None:
        raise UserError(f"{where}: the FMU does not support co-simulation: {path}")
    variables = {v.name: Variable(v.name, int(v.valueReference), v.type, v.causality or "local",
                                  v.variability or "continuous", _start_value(v), v.unit)
                 for v in md.modelVariables}
    return md, variables


# --------------------------------------------------------------------------- semantics

def _multiple_of(value: float, base: float) -> int | None:
    """Integer n with n·base = value (to MULTIPLE_TOLERANCE), else None."""
    n = round(value / base)
    if n < 1 or abs(n * base - value) > MULTIPLE_TOLERANCE * max(value, base):
        return None
    return n


def _convert_parameter(var: Variable, value, where: str):
    if var.type == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise UserError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if var.type in ("Integer", "Enumeration") and isinstance(value, int) \
            and not isinstance(value, bool):
        return value
    if var.type == "Boolean" and isinstance(value, bool):
        return value
    if var.type == "String" and isinstance(value, str):
        return value
    expected = {"Real": "a number", "Integer": "an integer", "Enumeration": "an integer",
                "Boolean": "true or false", "String": "a string"}.get(var.type, var.type)
    raise UserError(f"{where}: {var.name} is {var.type}, expected {expected}, got {value!r}")


def _split_variable(text: str) -> tuple[str, str | None]:
    instance, _, var = text.strip().partition(".")
    return instance, (var or None)


def _resolve_connections(data: dict, instances: dict[str, Instance], source: _Source,
                         sources: list[_Source]) -> list[Connection]:
    connections: list[Connection] = []
    targets: dict[tuple[str, str], str] = {}
    for index, text in enumerate(data.get("connections", [])):
        line = next((s.where(s.line_of(text)) for s in sources if s.line_of(text)),
                    str(source.path))
        where = f"{line}: connections[{index}] {text.strip()!r}"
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
            inputs = set(dst.names("input"))
            pairs = [(name, name) for name in src.names("output") if name in inputs]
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
    valid = instance.names(causality)
    var = instance.variables.get(name)
    if var is None:
        raise UserError(f"{where}: unknown variable {instance.name}.{name} (valid "
                        f"{causality}s of {instance.name}: {', '.join(valid)})")
    if var.causality != causality:
        role = "source" if causality == "output" else "destination"
        raise UserError(f"{where}: {role} {instance.name}.{name} is an {var.causality}, expected "
                        f"an {causality} ({causality}s of {instance.name}: {', '.join(valid)})")


def _resolve_record(data: dict, instances: dict[str, Instance], connected: dict,
                    event_parameters: list[tuple[str, str]], where: str) -> list[tuple[str, str]]:
    """Recorded variables: outputs, unconnected Real inputs and the tunable parameters that
    events change (the master's own signals)."""
    recordable: list[tuple[str, str]] = []
    for inst in instances.values():
        recordable += [(inst.name, v.name) for v in inst.variables.values()
                       if v.type == "Real" and v.causality == "output"]
    for inst in instances.values():
        recordable += [(inst.name, v.name) for v in inst.variables.values()
                       if v.type == "Real" and v.causality == "input"
                       and (inst.name, v.name) not in connected]
    recordable += [p for p in event_parameters if p not in recordable]
    patterns = data.get("record", {}).get("variables")
    if patterns is None:
        return recordable
    chosen: list[tuple[str, str]] = []
    for index, pattern in enumerate(patterns):
        inst_name, var = _split_variable(pattern)
        if inst_name not in instances:
            raise UserError(f"{where}: record.variables[{index}] {pattern!r}: unknown instance "
                            f"{inst_name!r} (instances: {', '.join(instances)})")
        if var in (None, "*"):
            matches = [rv for rv in recordable if rv[0] == inst_name]
        else:
            matches = [(inst_name, var)] if (inst_name, var) in recordable else []
            if not matches:
                valid = [n for i, n in recordable if i == inst_name]
                hint = (f"; it is a connected input, record its source "
                        f"{'.'.join(connected[(inst_name, var)])}"
                        if (inst_name, var) in connected else "")
                raise UserError(f"{where}: record.variables[{index}] {pattern!r}: not a "
                                f"recordable variable{hint} (recordable of {inst_name}: "
                                f"{', '.join(valid)})")
        chosen += [m for m in matches if m not in chosen]
    return chosen


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = (),
                  algorithm: str | None = None) -> Scenario:
    """Read, merge, validate and resolve a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML scenario file, or an SSP archive (``.ssp``) exported by ``quadcosim
        export-ssp`` or another tool.
    overrides : sequence of str
        ``inst.var=value`` (a parameter or an unconnected input's start value) or
        ``field=value`` (a top-level field such as ``stop_time``), applied after ``extends``.
    algorithm : str, optional
        ``gauss-seidel`` or ``jacobi``, overriding the file's ``algorithm``.

    Returns
    -------
    Scenario
        With every FMU's model description read; the project's own FMUs are built (cached)
        when they are missing or out of date.

    Raises
    ------
    UserError
        One line naming the file and the field or line, and what was expected.
    """
    path = Path(path)
    if path.suffix.lower() == ".ssp":  # an SSP archive (docs/interop.md)
        from quadcosim.interop import scenario_from_ssp

        return scenario_from_ssp(path, overrides, algorithm)
    data, sources = _read_with_extends(path)
    source = sources[0]
    _apply_overrides(data, list(overrides))
    if algorithm is not None:
        data["algorithm"] = algorithm
    _validate_schema(data, sources)

    def at(*field_path) -> str:
        return f"{_where(sources, field_path)}: {_field_name(field_path)}"

    instances: dict[str, Instance] = {}
    explicit_steps: dict[str, float] = {}
    for name, spec in data["instances"].items():
        fmu_path = _resolve_fmu(spec["fmu"], path.parent, at("instances", name, "fmu"))
        md, variables = read_fmu(fmu_path, at("instances", name, "fmu"))
        parameters = {}
        for pname, value in spec.get("parameters", {}).items():
            where = at("instances", name, "parameters", pname)
            var = variables.get(pname)
            settable = [v.name for v in variables.values()
                        if v.causality in ("parameter", "input")]
            if var is None:
                raise UserError(f"{where}: unknown parameter of {name} (parameters and inputs: "
                                f"{', '.join(settable)})")
            if var.causality not in ("parameter", "input") or var.variability == "constant":
                raise UserError(f"{where}: {name}.{pname} is a {var.variability} "
                                f"{var.causality}; only parameters and inputs can be set")
            parameters[pname] = _convert_parameter(var, value, where)
            if pname == "waypoints_file" and value and not Path(value).is_absolute():
                # relative to the scenario file, as the metrics read it; the FMU opens the path
                # it is given relative to the working directory
                parameters[pname] = str((path.parent / value).resolve())
        step = spec.get("step")
        sample_time = parameters.get("sample_time", getattr(variables.get("sample_time"),
                                                            "start", None))
        if step is not None and isinstance(sample_time, float) and \
                abs(step - sample_time) > MULTIPLE_TOLERANCE * step:
            raise UserError(f"{at('instances', name, 'step')}: step {step} s differs from the "
                            f"FMU's sample_time {sample_time} s; give one of them")
        if step is None and isinstance(sample_time, float):
            step = sample_time
        if step is not None:
            explicit_steps[name] = float(step)
        instances[name] = Instance(name, fmu_path, md, variables, 0.0, 0,
                                   bool(spec.get("sampled_data", False)), parameters)

    base_step = data.get("step", min(explicit_steps.values(), default=None))
    if base_step is None:
        raise UserError(f"{source.path}: step: no instance has a step or a sample_time; give "
                        f"the base step 'step' (s)")
    base_step = float(base_step)
    for name, inst in instances.items():
        inst.step = explicit_steps.get(name, base_step)
        ratio = _multiple_of(inst.step, base_step)
        if ratio is None:
            raise UserError(f"{at('instances', name, 'step')}: step {inst.step} s of {name} is "
                            f"not an integer multiple of the base step {base_step} s")
        inst.ratio = ratio

    start_time = float(data.get("start_time", 0.0))
    stop_time = float(data["stop_time"])
    if stop_time <= start_time:
        raise UserError(f"{at('stop_time')}: expected stop_time > start_time = {start_time} s")
    n_steps = _multiple_of(stop_time - start_time, base_step)
    if n_steps is None:
        raise UserError(f"{at('stop_time')}: the run length {stop_time - start_time} s is not an "
                        f"integer multiple of the base step {base_step} s")

    for inst in instances.values():
        if n_steps % inst.ratio:
            raise UserError(f"{at('instances', inst.name, 'step')}: the run length "
                            f"{stop_time - start_time:g} s is not an integer multiple of the "
                            f"step {inst.step:g} s of {inst.name}")

    connections = _resolve_connections(data, instances, source, sources)
    connected = {c.target for c in connections}
    for inst in instances.values():
        for var in inst.variables.values():
            if var.causality == "input" and (inst.name, var.name) not in connected \
                    and var.start is None and var.name not in inst.parameters:
                raise UserError(f"{_where(sources, ('instances', inst.name))}: instances."
                                f"{inst.name}: input {var.name} is not connected and has no start "
                                f"value; connect it or give instances.{inst.name}.parameters."
                                f"{var.name}")

    order = data.get("order")
    if order is not None and sorted(order) != sorted(instances):
        raise UserError(f"{at('order')}: expected every instance exactly once "
                        f"({', '.join(instances)}), got {', '.join(order)}")

    events = []
    for index, spec in enumerate(data.get("events", [])):
        where = at("events", index)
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
        value = float(spec.get("value", 0.0))
        if not math.isfinite(value):
            raise UserError(f"{where}.value: expected a finite number, got {value!r}")
        events.append(EventSpec(t, (inst_name, var_name), spec["action"], value,
                                float(spec.get("duration", 0.0)),
                                f"events[{index}] {spec['action']} {spec['variable']}"))
    events.sort(key=lambda e: e.time)

    record = data.get("record", {})
    interval = float(record.get("interval", base_step))
    record_every = _multiple_of(interval, base_step)
    if record_every is None or n_steps % record_every:
        raise UserError(f"{at('record', 'interval')}: {interval} s is not an integer multiple of "
                        f"the base step {base_step} s that divides the run length")
    event_parameters = [e.variable for e in events
                        if instances[e.variable[0]].variables[e.variable[1]].causality
                        == "parameter"]
    record_variables = _resolve_record(data, instances,
                                       {c.target: c.source for c in connections},
                                       event_parameters,
                                       str(source.path))

    metrics = dict(data.get("metrics", {}))
    return Scenario(
        path=path, name=data.get("name", path.stem), description=data.get("description", ""),
        start_time=start_time, stop_time=stop_time, base_step=base_step, n_steps=n_steps,
        algorithm=data.get("algorithm", "gauss-seidel"), order=order, instances=instances,
        connections=connections, events=events, record_variables=record_variables,
        record_every=record_every, record_format=record.get("format", "csv"),
        plots=bool(record.get("plots", True)),
        out=Path(data["out"]) if "out" in data else None, metrics=metrics,
        overrides=list(overrides))


# --------------------------------------------------------------------------- writing TOML

def toml_value(value) -> str:
    """``value`` as a one-line TOML value (inline tables and arrays, exact floats)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)  # shortest text that reads back as the same float
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are valid TOML
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}"
                               for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def toml_document(data: dict) -> str:
    """A TOML document of ``data``, one top-level key per line (inline values): how a scenario
    built in memory (a campaign sample, an imported SSP system) reaches :func:`load_scenario`."""
    return "".join(f"{json.dumps(str(k))} = {toml_value(v)}\n" for k, v in data.items())


__all__ = ["ALGORITHMS", "Connection", "EVENT_ACTIONS", "EventSpec", "Instance", "PROJECT_FMUS",
           "Scenario", "Variable", "load_scenario", "merged_scenario_data", "project_fmu_dir",
           "read_fmu", "read_toml_file", "toml_document", "toml_value"]
