"""Import an SSP 1.0 archive as the orchestrator's :class:`Scenario`.

:func:`scenario_from_ssp` checks the archive (a zip, no member escaping it, a
``SystemStructure.ssd`` valid against the SSP 1.0 schema, every component's FMU present,
every connector a variable of its FMU with the matching causality, every connection between
declared connectors), extracts the FMUs, reads the parameter sets and quadcosim's
annotations, and then hands the result to the orchestrator's own
:func:`~quadcosim.orchestrator.scenario.load_scenario` as an equivalent scenario table, so
that an SSP archive and a TOML file are validated and resolved by the same code and give the
same :class:`Scenario` (hence the same run). Every problem is one :class:`UserError` line
naming the archive, the member and the element.
"""

from __future__ import annotations

import atexit
import json
import math
import posixpath
import re
import shutil
import tempfile
import warnings
import zipfile
from pathlib import Path
from urllib.parse import unquote, urlparse

from quadcosim.errors import UserError
from quadcosim.orchestrator.scenario import toml_document

from .common import (
    FMU_MIME_TYPE,
    KNOWN_ANNOTATIONS,
    MULTIRATE_ANNOTATION,
    NS,
    SCENARIO_ANNOTATION,
    SSD_NAME,
    SSV_MIME_TYPE,
    SSPWarning,
    q,
    require_lxml,
    schema_errors,
)

_KIND_CAUSALITY = {"input": "input", "output": "output", "parameter": "parameter",
                   "calculatedParameter": "calculatedParameter"}
_NAME_PATTERN = re.compile(r"[^A-Za-z0-9_.+-]")


# --------------------------------------------------------------------------- archive level

class _Archive:
    """An opened ``.ssp`` with error locations ``archive!/member:line``."""

    def __init__(self, path: Path):
        self.path = path
        if not path.is_file():
            raise UserError(f"{path}: SSP archive not found")
        try:
            self.zip = zipfile.ZipFile(path)
        except zipfile.BadZipFile:
            raise UserError(f"{path}: not an SSP archive (not a zip file)") from None
        except OSError as exc:
            raise UserError(f"{path}: cannot read the SSP archive ({exc})") from None
        self.names = set(self.zip.namelist())
        for name in self.zip.namelist():
            if _escapes(name):
                raise UserError(f"{self.at(name)}: archive member path escapes the archive "
                                f"(absolute or '..'); refusing to read it")

    def at(self, member: str, line: int | None = None) -> str:
        return f"{self.path}!/{member}" + (f":{line}" if line else "")

    def read(self, member: str, where: str) -> bytes:
        if member not in self.names:
            raise UserError(f"{where}: {member} is missing from the archive")
        return self.zip.read(member)

    def xml(self, member: str, where: str, kind: str):
        """Parse and schema-validate an XML member (``kind`` ``ssd`` or ``ssv``)."""
        from lxml import etree

        data = self.read(member, where)
        try:
            root = etree.fromstring(data, parser=etree.XMLParser(resolve_entities=False,
                                                                 no_network=True))
        except etree.XMLSyntaxError as exc:
            raise UserError(f"{self.at(member, exc.lineno)}: not well-formed XML "
                            f"({' '.join(str(exc).split())})") from None
        errors = schema_errors(root, kind)
        if errors:
            first = errors[0].removeprefix("line ")
            line, _, message = first.partition(": ")
            raise UserError(f"{self.at(member, int(line) if line.isdigit() else None)}: not "
                            f"valid against the SSP 1.0 schema: {message}")
        return root

    def member_of(self, uri: str, base: str, where: str) -> str:
        """The archive member a relative URI names (resolved against ``base``'s folder)."""
        parsed = urlparse(uri)
        if parsed.scheme or parsed.netloc:
            raise UserError(f"{where}: {uri!r} is not inside the archive (only relative "
                            f"references to archive members are supported)")
        relative = unquote(parsed.path)
        joined = posixpath.join(posixpath.dirname(base), relative)
        if relative.startswith("/") or _escapes(joined):
            raise UserError(f"{where}: {uri!r} escapes the archive")
        return posixpath.normpath(joined)


def _escapes(name: str) -> bool:
    """True for an absolute path or one that climbs above the archive root (zip-slip)."""
    if name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name) or "\\" in name:
        return True
    parts = [p for p in posixpath.normpath(name).split("/") if p not in ("", ".")]
    return bool(parts) and parts[0] == ".."


def _extract_dir() -> Path:
    """A folder for the FMUs of imported archives, removed when the process exits."""
    folder = Path(tempfile.mkdtemp(prefix="quadcosim-ssp-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


# --------------------------------------------------------------------------- SSD content

def _element_where(archive: _Archive, element, label: str) -> str:
    return f"{archive.at(SSD_NAME, element.sourceline)}: {label}"


def _parameter_value(parameter, where: str):
    """(value, SSV type) of one ``ssv:Parameter``."""
    for kind in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary"):
        entry = parameter.find(q("ssv", kind))
        if entry is None:
            continue
        text = entry.get("value")
        if kind == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise UserError(f"{where}: expected a finite number, got {text!r}")
            return value, kind
        if kind == "Integer":
            return int(text), kind
        if kind == "Boolean":
            return text.strip() in ("true", "1"), kind
        if kind == "String":
            return text, kind
        raise UserError(f"{where}: {kind} parameter values are not supported")
    raise UserError(f"{where}: no value")


def _parameter_set(archive: _Archive, binding, component_name: str | None, ssd_where: str):
    """(name, value, where) of a ParameterBinding's values, prefix applied."""
    if binding.get("type", SSV_MIME_TYPE) != SSV_MIME_TYPE:
        raise UserError(f"{ssd_where}: parameter source type {binding.get('type')!r} is not "
                        f"supported (expected {SSV_MIME_TYPE})")
    if binding.find(q("ssd", "ParameterMapping")) is not None:
        raise UserError(f"{ssd_where}: ParameterMapping is not supported (the values would "
                        f"not be the ones the mapping asks for)")
    if binding.get("sourceBase", "SSD") != "SSD":
        raise UserError(f"{ssd_where}: sourceBase={binding.get('sourceBase')!r} is not "
                        f"supported (parameter sets inside an FMU)")
    source = binding.get("source")
    if source is not None:
        member = archive.member_of(source, SSD_NAME, f"{ssd_where}: source")
        root = archive.xml(member, f"{ssd_where}: source", "ssv")
        locate = lambda element: archive.at(member, element.sourceline)  # noqa: E731
    else:
        root = binding.find(f"{q('ssd', 'ParameterValues')}/{q('ssv', 'ParameterSet')}")
        if root is None:
            raise UserError(f"{ssd_where}: neither a source nor inline ParameterValues")
        locate = lambda element: archive.at(SSD_NAME, element.sourceline)  # noqa: E731
    prefix = binding.get("prefix", "")
    values = []
    for parameter in root.iterfind(f"{q('ssv', 'Parameters')}/{q('ssv', 'Parameter')}"):
        name = prefix + parameter.get("name")
        where = f"{locate(parameter)}: Parameter {parameter.get('name')!r}"
        value, _ = _parameter_value(parameter, where)
        values.append((name, value, where))
    return values


def _check_connector(archive, inst_name, connector, variables, fmu_member):
    name, kind = connector.get("name"), connector.get("kind")
    where = _element_where(archive, connector, f"Component {inst_name!r} Connector {name!r}")
    var = variables.get(name)
    if var is None:
        raise UserError(f"{where}: {fmu_member} has no variable {name!r}")
    if _KIND_CAUSALITY.get(kind) != var.causality:
        raise UserError(f"{where}: kind {kind!r} does not match the FMU variable's causality "
                        f"{var.causality!r}")


def _annotations(archive: _Archive, root) -> dict[str, object]:
    """quadcosim's annotation contents by type; every other annotation is a warning."""
    found: dict[str, object] = {}
    for annotation in root.iter(q("ssc", "Annotation")):
        kind = annotation.get("type")
        content = next(iter(annotation), None)
        if kind in KNOWN_ANNOTATIONS and content is not None and \
                content.get("version") == "1" and content.tag in (q("qc", "MultiRate"),
                                                                  q("qc", "Scenario")):
            found[kind] = content
            continue
        note = "" if kind not in KNOWN_ANNOTATIONS else " (unsupported version or content)"
        warnings.warn(f"{archive.at(SSD_NAME, annotation.sourceline)}: ignoring annotation "
                      f"type {kind!r}{note}", SSPWarning, stacklevel=3)
    return found


def _float(element, attribute: str, where: str) -> float:
    text = element.get(attribute)
    try:
        return float(text)
    except (TypeError, ValueError):
        raise UserError(f"{where}: {attribute}: expected a number, got {text!r}") from None


def _multirate_table(archive, content, data: dict) -> None:
    where = _element_where(archive, content, f"annotation {MULTIRATE_ANNOTATION}")
    data["step"] = _float(content, "baseStep", where)
    data["algorithm"] = content.get("algorithm", "gauss-seidel")
    if content.get("order"):
        data["order"] = content.get("order").split()
    for component in content.iterfind(q("qc", "Component")):
        name = component.get("name")
        label = f"annotation {MULTIRATE_ANNOTATION} Component {name!r}"
        if name not in data["instances"]:
            raise UserError(f"{_element_where(archive, component, label)}: no such component "
                            f"(components: {', '.join(data['instances'])})")
        spec = data["instances"][name]
        spec["step"] = _float(component, "step", _element_where(archive, component, label))
        spec["sampled_data"] = component.get("sampledData", "false") in ("true", "1")


def _scenario_table(archive, content, data: dict) -> list[str]:
    """Events, recording, metrics and output folder into ``data``; the event labels."""
    where = _element_where(archive, content, f"annotation {SCENARIO_ANNOTATION}")
    if content.get("out"):
        data["out"] = content.get("out")
    events, labels = [], []
    for event in content.iterfind(f"{q('qc', 'Events')}/{q('qc', 'Event')}"):
        at = _element_where(archive, event, f"annotation {SCENARIO_ANNOTATION} Event")
        spec = {"time": _float(event, "time", at), "variable": event.get("variable", ""),
                "action": event.get("action", ""), "value": _float(event, "value", at)}
        duration = _float(event, "duration", at) if event.get("duration") else 0.0
        if duration:
            spec["duration"] = duration
        events.append(spec)
        labels.append(event.get("label", ""))
    if events:
        data["events"] = events
    record = content.find(q("qc", "Record"))
    if record is not None:
        table = {"interval": _float(record, "interval", where),
                 "format": record.get("format", "csv"),
                 "plots": record.get("plots", "true") in ("true", "1")}
        names = [v.get("name") for v in record.iterfind(q("qc", "Variable"))]
        table["variables"] = names
        data["record"] = table
    metrics = content.find(q("qc", "Metrics"))
    if metrics is not None and (metrics.text or "").strip():
        try:
            data["metrics"] = json.loads(metrics.text)
        except json.JSONDecodeError as exc:
            raise UserError(f"{_element_where(archive, metrics, 'Metrics')}: not JSON "
                            f"({exc})") from None
    return labels


def ssp_table(path: str | Path, extract_to: str | Path | None = None) -> tuple[dict, list[str]]:
    """The scenario table (what a TOML scenario file holds) of an SSP archive.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` archive.
    extract_to : str or Path, optional
        Folder for the extracted FMUs; default a temporary folder removed at exit.

    Returns
    -------
    data : dict
        ``name``, ``description``, ``start_time``, ``stop_time``, ``step``, ``algorithm``,
        ``instances`` (``fmu`` = the extracted file), ``connections``, ``events``, ``record``,
        ``metrics`` … as :func:`load_scenario` reads them from TOML.
    event_labels : list of str
        The exported events' labels, in order.

    Raises
    ------
    UserError
        Malformed archive or system structure.
    """
    from quadcosim.orchestrator.scenario import read_fmu

    require_lxml("reading an SSP archive")
    archive = _Archive(Path(path))
    if SSD_NAME not in archive.names:
        raise UserError(f"{archive.path}: no {SSD_NAME} in the archive (members: "
                        f"{', '.join(sorted(archive.names)[:8]) or 'none'})")
    root = archive.xml(SSD_NAME, archive.at(SSD_NAME), "ssd")
    system = root.find(q("ssd", "System"))
    data: dict = {"name": _NAME_PATTERN.sub("_", root.get("name") or archive.path.stem),
                  "instances": {}}
    if root.get("description"):
        data["description"] = root.get("description")

    for nested in system.iterfind(f"{q('ssd', 'Elements')}/{q('ssd', 'System')}"):
        raise UserError(f"{_element_where(archive, nested, 'System ' + repr(nested.get('name')))}"
                        f": nested systems are not supported (flatten the system)")
    if system.find(f"{q('ssd', 'Connectors')}") is not None:
        warnings.warn(f"{archive.at(SSD_NAME, system.sourceline)}: the system's own connectors "
                      f"are ignored (a scenario has no outside)", SSPWarning, stacklevel=2)

    folder = Path(extract_to) if extract_to is not None else _extract_dir()
    folder.mkdir(parents=True, exist_ok=True)
    extracted: dict[str, Path] = {}
    declared: dict[str, dict[str, str]] = {}  # component -> connector name -> kind
    variables_of: dict[str, dict] = {}
    for component in system.iterfind(f"{q('ssd', 'Elements')}/{q('ssd', 'Component')}"):
        name = component.get("name")
        where = _element_where(archive, component, f"Component {name!r}")
        if name in data["instances"]:
            raise UserError(f"{where}: a second component with this name")
        if component.get("type", FMU_MIME_TYPE) != FMU_MIME_TYPE:
            raise UserError(f"{where}: type {component.get('type')!r} is not supported "
                            f"(expected {FMU_MIME_TYPE})")
        member = archive.member_of(component.get("source"), SSD_NAME, f"{where}: source")
        if member not in archive.names:
            raise UserError(f"{where}: source {component.get('source')!r}: FMU missing from "
                            f"the archive")
        if member not in extracted:
            target = folder / f"{len(extracted)}-{posixpath.basename(member)}"
            target.write_bytes(archive.zip.read(member))
            extracted[member] = target
        _, variables = read_fmu(extracted[member], f"{where}: source {member}")
        variables_of[name] = variables
        declared[name] = {}
        for connector in component.iterfind(f"{q('ssd', 'Connectors')}/{q('ssd', 'Connector')}"):
            _check_connector(archive, name, connector, variables, member)
            declared[name][connector.get("name")] = connector.get("kind")
        data["instances"][name] = {"fmu": str(extracted[member].resolve()), "parameters": {}}
        for binding in component.iterfind(f"{q('ssd', 'ParameterBindings')}/"
                                          f"{q('ssd', 'ParameterBinding')}"):
            bwhere = _element_where(archive, binding, f"Component {name!r} ParameterBinding")
            for pname, value, pwhere in _parameter_set(archive, binding, name, bwhere):
                if pname not in variables:
                    raise UserError(f"{pwhere}: {member} has no variable {pname!r}")
                data["instances"][name]["parameters"][pname] = value

    # A binding on the system itself names parameters hierarchically: "component.variable".
    for binding in system.iterfind(f"{q('ssd', 'ParameterBindings')}/"
                                   f"{q('ssd', 'ParameterBinding')}"):
        bwhere = _element_where(archive, binding, "System ParameterBinding")
        for pname, value, pwhere in _parameter_set(archive, binding, None, bwhere):
            inst, _, var = pname.partition(".")
            if inst not in data["instances"] or var not in variables_of[inst]:
                raise UserError(f"{pwhere}: no component variable {pname!r} (expected "
                                f"'component.variable')")
            data["instances"][inst]["parameters"][var] = value

    connections = []
    for index, connection in enumerate(system.iterfind(f"{q('ssd', 'Connections')}/"
                                                       f"{q('ssd', 'Connection')}")):
        ends = [(connection.get("startElement"), connection.get("startConnector")),
                (connection.get("endElement"), connection.get("endConnector"))]
        text = " -> ".join(f"{e or '(system)'}.{c}" for e, c in ends)
        where = _element_where(archive, connection, f"Connection[{index}] {text}")
        for (element, connector), role in zip(ends, ("output", "input")):
            if element is None:
                raise UserError(f"{where}: connections to the system's own connectors are "
                                f"not supported")
            if element not in declared:
                raise UserError(f"{where}: no component {element!r} (components: "
                                f"{', '.join(declared)})")
            if connector not in declared[element]:
                raise UserError(f"{where}: component {element!r} has no connector "
                                f"{connector!r} (its connectors: "
                                f"{', '.join(declared[element]) or 'none'})")
            if declared[element][connector] != role:
                raise UserError(f"{where}: {element}.{connector} is a "
                                f"{declared[element][connector]} connector, expected an "
                                f"{role}")
        # LinearTransformation, BooleanMappingTransformation, ... (ssc:GTransformationChoice)
        if any(str(child.tag).startswith(f"{{{NS['ssc']}}}") for child in connection):
            raise UserError(f"{where}: transformations on connections are not supported")
        connections.append(f"{ends[0][0]}.{ends[0][1]} -> {ends[1][0]}.{ends[1][1]}")
    data["connections"] = connections

    experiment = root.find(q("ssd", "DefaultExperiment"))
    if experiment is not None:
        ewhere = _element_where(archive, experiment, "DefaultExperiment")
        if experiment.get("startTime") is not None:
            data["start_time"] = _float(experiment, "startTime", ewhere)
        if experiment.get("stopTime") is not None:
            data["stop_time"] = _float(experiment, "stopTime", ewhere)

    found = _annotations(archive, root)
    labels: list[str] = []
    if MULTIRATE_ANNOTATION in found:
        _multirate_table(archive, found[MULTIRATE_ANNOTATION], data)
    else:
        warnings.warn(f"{archive.at(SSD_NAME)}: no {MULTIRATE_ANNOTATION} annotation: each "
                      f"component steps at its sample_time if it has one, else at the "
                      f"smallest of those (or --set step=...)", SSPWarning, stacklevel=2)
    if SCENARIO_ANNOTATION in found:
        labels = _scenario_table(archive, found[SCENARIO_ANNOTATION], data)
    for spec in data["instances"].values():
        if not spec["parameters"]:
            del spec["parameters"]
    return data, labels


# --------------------------------------------------------------------------- to a Scenario

def scenario_from_ssp(path: str | Path, overrides=(), algorithm: str | None = None,
                      extract_to: str | Path | None = None):
    """Read an SSP archive as the orchestrator's :class:`Scenario`.

    Same signature and result as :func:`quadcosim.orchestrator.scenario.load_scenario`, so the
    loader can dispatch on the file suffix.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` archive.
    overrides : sequence of str
        ``inst.var=value`` or ``field=value`` (e.g. ``stop_time=2``), as for TOML.
    algorithm : str, optional
        ``gauss-seidel`` or ``jacobi``, overriding the archive's.
    extract_to : str or Path, optional
        Folder for the extracted FMUs (default a temporary folder removed at exit).

    Returns
    -------
    Scenario
        ``path`` is the archive, each instance's ``fmu_path`` the FMU extracted from it.

    Raises
    ------
    UserError
        One line naming the archive, the member and line, and the element.

    Warns
    -----
    SSPWarning
        An annotation quadcosim does not know, or a missing quadcosim annotation.
    """
    from quadcosim.orchestrator.scenario import load_scenario

    path = Path(path)
    data, labels = ssp_table(path, extract_to)
    with tempfile.TemporaryDirectory(prefix="quadcosim-ssp-") as tmp:
        table = Path(tmp) / f"{data['name']}.toml"
        table.write_text(toml_document(data), encoding="utf-8")
        try:
            scenario = load_scenario(table, list(overrides), algorithm)
        except UserError as exc:
            # Lines of the generated table mean nothing to the user: name the archive.
            message = re.sub(rf"{re.escape(str(table))}(:\d+)?",
                             f"{path} (scenario from {SSD_NAME})", str(exc))
            raise UserError(message) from None
    scenario.path = path
    if len(labels) == len(scenario.events) and all(labels):
        scenario.events = [type(e)(e.time, e.variable, e.action, e.value, e.duration, label)
                           for e, label in zip(scenario.events, labels)]
    return scenario


__all__ = ["scenario_from_ssp", "ssp_table"]
