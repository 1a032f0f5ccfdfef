"""Import an SSP 1.0 archive as the orchestrator's :class:`Scenario`.

:func:`scenario_from_ssp` checks the archive (a zip, no member escaping it, a
``SystemStructure.ssd`` valid against the SSP 1.0 schema, every component's FMU present,
every connector a variable of its FMU with the matching causality, every connection between
declared connectors), extracts the FMUs, reads the parameter sets and quadcosim's
annotations, and produces the same plain data a TOML scenario file holds, as a
:class:`~quadcosim.orchestrator.parse.ScenarioDocument` whose locations are the archive's
elements (:func:`parse_ssp`). The orchestrator's
:func:`~quadcosim.orchestrator.resolve.resolve_scenario` then validates and resolves it with
the same code as a TOML file, so both give the same :class:`Scenario` (hence the same run).
Every problem is one :class:`UserError` line naming the archive, the member and the element.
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
import zlib
from pathlib import Path
from urllib.parse import unquote, urlparse

from quadcosim.errors import UserError
from quadcosim.orchestrator.fmu import PathResolver, read_fmu
from quadcosim.orchestrator.parse import MAX_NESTING, ScenarioDocument, nesting_error
from quadcosim.orchestrator.resolve import resolve_scenario

from .common import (
    CONNECTOR_KINDS,
    FMU_MIME_TYPE,
    KNOWN_ANNOTATIONS,
    MULTIRATE_ANNOTATION,
    NS,
    OSP_ANNOTATION,
    SCENARIO_ANNOTATION,
    SSD_NAME,
    SSV_MIME_TYPE,
    SSPWarning,
    q,
    require_lxml,
    schema_errors,
)

#: Size limits of the members read (uncompressed bytes): XML documents are parsed in memory,
#: FMUs are streamed to disk.
MAX_XML_BYTES = 16 * 2**20
MAX_FMU_BYTES = 2**30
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

    def _open(self, member: str, where: str, limit: int):
        if member not in self.names:
            raise UserError(f"{where}: {member} is missing from the archive")
        info = self.zip.getinfo(member)
        if info.file_size > limit:
            raise UserError(f"{self.at(member)}: {info.file_size} bytes uncompressed, more "
                            f"than the limit of {limit} bytes for this member")
        return self.zip.open(info)

    def _copy(self, member: str, where: str, limit: int, sink) -> None:
        """Stream ``member`` into ``sink`` (``write``), at most ``limit`` bytes."""
        total = 0
        try:
            with self._open(member, where, limit) as stream:
                while chunk := stream.read(1 << 20):
                    total += len(chunk)
                    if total > limit:  # the declared size can lie (a zip bomb)
                        raise UserError(f"{self.at(member)}: more than the limit of {limit} "
                                        f"bytes for this member")
                    sink(chunk)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:
            raise UserError(f"{self.at(member)}: the archive is corrupt "
                            f"({' '.join(str(exc).split())})") from None
        except (NotImplementedError, RuntimeError) as exc:  # a compression, an encryption
            raise UserError(f"{self.at(member)}: cannot read this member "
                            f"({' '.join(str(exc).split())})") from None

    def read(self, member: str, where: str) -> bytes:
        """An XML member's bytes (at most MAX_XML_BYTES)."""
        parts: list[bytes] = []
        self._copy(member, where, MAX_XML_BYTES, parts.append)
        return b"".join(parts)

    def extract_member(self, member: str, target: Path, where: str) -> None:
        """Stream an FMU member to ``target`` (at most MAX_FMU_BYTES)."""
        with open(target, "wb") as f:
            self._copy(member, where, MAX_FMU_BYTES, f.write)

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
    """The value of one ``ssv:Parameter``, as the Python value of its SSV type."""
    for kind in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary"):
        entry = parameter.find(q("ssv", kind))
        if entry is None:
            continue
        text = entry.get("value")
        if kind == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise UserError(f"{where}: expected a finite number, got {text!r}")
            return value
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return text.strip() in ("true", "1")
        if kind == "String":
            return text
        raise UserError(f"{where}: {kind} parameter values are not supported")
    raise UserError(f"{where}: no value")


def _parameter_set(archive: _Archive, binding, ssd_where: str):
    """(name, value, place, where) of a ParameterBinding's values, prefix applied: ``place``
    the parameter's file and line, ``where`` that and its name, for messages."""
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
        place = locate(parameter)
        where = f"{place}: Parameter {parameter.get('name')!r}"
        values.append((name, _parameter_value(parameter, where), place, where))
    return values


def _check_connector(archive, inst_name, connector, variables, fmu_member):
    name, kind = connector.get("name"), connector.get("kind")
    where = _element_where(archive, connector, f"Component {inst_name!r} Connector {name!r}")
    var = variables.get(name)
    if var is None:
        raise UserError(f"{where}: {fmu_member} has no variable {name!r}")
    if kind not in CONNECTOR_KINDS or kind != var.causality:
        raise UserError(f"{where}: kind {kind!r} does not match the FMU variable's causality "
                        f"{var.causality!r}")


def _annotations(archive: _Archive, root) -> dict[str, object]:
    """quadcosim's annotation contents by type; every other annotation is a warning."""
    found: dict[str, object] = {}
    for annotation in root.iter(q("ssc", "Annotation")):
        kind = annotation.get("type")
        content = next(iter(annotation), None)
        if kind == OSP_ANNOTATION:  # step hints for libcosim and ecos, also in MultiRate
            continue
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


def _multirate_table(archive, content, data: dict, places: dict) -> None:
    where = _element_where(archive, content, f"annotation {MULTIRATE_ANNOTATION}")
    for key in ("step", "algorithm", "order"):
        places[(key,)] = archive.at(SSD_NAME, content.sourceline)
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
        places[("instances", name, "step")] = places[("instances", name, "sampled_data")] = \
            archive.at(SSD_NAME, component.sourceline)
        spec["step"] = _float(component, "step", _element_where(archive, component, label))
        spec["sampled_data"] = component.get("sampledData", "false") in ("true", "1")


def _scenario_table(archive, content, data: dict, places: dict) -> None:
    """Events, recording, metrics and output folder into ``data``."""
    where = _element_where(archive, content, f"annotation {SCENARIO_ANNOTATION}")
    out = content.get("out")
    if out:
        parts = Path(out).parts
        if Path(out).is_absolute() or ".." in parts:
            # an archive never chooses where results go outside the working folder
            warnings.warn(f"{where}: ignoring out={out!r}: an archive may only name a folder "
                          f"inside the working folder (give --out)", SSPWarning, stacklevel=3)
        else:
            data["out"] = out
            places[("out",)] = archive.at(SSD_NAME, content.sourceline)
    events = []
    for index, event in enumerate(content.iterfind(f"{q('qc', 'Events')}/{q('qc', 'Event')}")):
        places[("events", index)] = archive.at(SSD_NAME, event.sourceline)
        at = _element_where(archive, event, f"annotation {SCENARIO_ANNOTATION} Event")
        spec = {"time": _float(event, "time", at), "variable": event.get("variable", ""),
                "action": event.get("action", ""), "value": _float(event, "value", at)}
        duration = _float(event, "duration", at) if event.get("duration") else 0.0
        if duration:
            spec["duration"] = duration
        if event.get("label"):
            spec["label"] = event.get("label")
        events.append(spec)
    if events:
        data["events"] = events
    record = content.find(q("qc", "Record"))
    if record is not None:
        places[("record",)] = archive.at(SSD_NAME, record.sourceline)
        table = {"interval": _float(record, "interval", where),
                 "format": record.get("format", "csv"),
                 "plots": record.get("plots", "true") in ("true", "1")}
        names = [v.get("name") for v in record.iterfind(q("qc", "Variable"))]
        table["variables"] = names
        data["record"] = table
    metrics = content.find(q("qc", "Metrics"))
    if metrics is not None and (metrics.text or "").strip():
        places[("metrics",)] = archive.at(SSD_NAME, metrics.sourceline)
        at = _element_where(archive, metrics, "Metrics")
        try:
            value = json.loads(metrics.text)
        except json.JSONDecodeError as exc:
            raise UserError(f"{at}: not JSON ({exc})") from None
        except RecursionError:  # the decoder recurses once per level of nesting
            raise UserError(f"{at}: tables and arrays nested more than {MAX_NESTING} "
                            f"levels deep") from None
        problem = nesting_error(value)
        if problem:
            raise UserError(f"{at}: {problem}")
        data["metrics"] = value


def parse_ssp(path: str | Path, extract_to: str | Path | None = None) -> ScenarioDocument:
    """An SSP archive as scenario data (what a TOML scenario file holds), with locations.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` archive.
    extract_to : str or Path, optional
        Folder for the extracted FMUs; default a temporary folder removed at exit.

    Returns
    -------
    ScenarioDocument
        ``data`` has ``name``, ``description``, ``start_time``, ``stop_time``, ``step``,
        ``algorithm``, ``instances`` (``fmu`` = the extracted file), ``connections``,
        ``events``, ``record``, ``metrics`` …; each field's place is its SSD element.

    Raises
    ------
    UserError
        Malformed archive or system structure.
    """
    require_lxml("reading an SSP archive")
    archive = _Archive(Path(path))
    if SSD_NAME not in archive.names:
        raise UserError(f"{archive.path}: no {SSD_NAME} in the archive (members: "
                        f"{', '.join(sorted(archive.names)[:8]) or 'none'})")
    root = archive.xml(SSD_NAME, archive.at(SSD_NAME), "ssd")
    system = root.find(q("ssd", "System"))
    name = _NAME_PATTERN.sub("_", root.get("name") or archive.path.stem).lstrip(".") or "ssp"
    data: dict = {"name": name, "instances": {}}
    places: dict[tuple, str] = {("name",): archive.at(SSD_NAME, root.sourceline)}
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
            archive.extract_member(member, target, f"{where}: source")
            extracted[member] = target
        variables = read_fmu(extracted[member], f"{where}: source {member}").variables
        variables_of[name] = variables
        declared[name] = {}
        for connector in component.iterfind(f"{q('ssd', 'Connectors')}/{q('ssd', 'Connector')}"):
            _check_connector(archive, name, connector, variables, member)
            declared[name][connector.get("name")] = connector.get("kind")
        data["instances"][name] = {"fmu": str(extracted[member].resolve()), "parameters": {}}
        places[("instances", name)] = archive.at(SSD_NAME, component.sourceline)
        for binding in component.iterfind(f"{q('ssd', 'ParameterBindings')}/"
                                          f"{q('ssd', 'ParameterBinding')}"):
            bwhere = _element_where(archive, binding, f"Component {name!r} ParameterBinding")
            for pname, value, place, pwhere in _parameter_set(archive, binding, bwhere):
                if pname not in variables:
                    raise UserError(f"{pwhere}: {member} has no variable {pname!r}")
                data["instances"][name]["parameters"][pname] = value
                places[("instances", name, "parameters", pname)] = place

    # A binding on the system itself names parameters hierarchically: "component.variable".
    for binding in system.iterfind(f"{q('ssd', 'ParameterBindings')}/"
                                   f"{q('ssd', 'ParameterBinding')}"):
        bwhere = _element_where(archive, binding, "System ParameterBinding")
        for pname, value, place, pwhere in _parameter_set(archive, binding, bwhere):
            inst, _, var = pname.partition(".")
            if inst not in data["instances"] or var not in variables_of[inst]:
                raise UserError(f"{pwhere}: no component variable {pname!r} (expected "
                                f"'component.variable')")
            data["instances"][inst]["parameters"][var] = value
            places[("instances", inst, "parameters", var)] = place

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
        places[("connections", len(connections))] = archive.at(SSD_NAME, connection.sourceline)
        connections.append(f"{ends[0][0]}.{ends[0][1]} -> {ends[1][0]}.{ends[1][1]}")
    data["connections"] = connections

    experiment = root.find(q("ssd", "DefaultExperiment"))
    if experiment is not None:
        ewhere = _element_where(archive, experiment, "DefaultExperiment")
        for key, attribute in (("start_time", "startTime"), ("stop_time", "stopTime")):
            if experiment.get(attribute) is not None:
                data[key] = _float(experiment, attribute, ewhere)
                places[(key,)] = archive.at(SSD_NAME, experiment.sourceline)

    found = _annotations(archive, root)
    if MULTIRATE_ANNOTATION in found:
        _multirate_table(archive, found[MULTIRATE_ANNOTATION], data, places)
    else:
        warnings.warn(f"{archive.at(SSD_NAME)}: no {MULTIRATE_ANNOTATION} annotation: each "
                      f"component steps at its sample period or default step (or give "
                      f"--set step=...)", SSPWarning, stacklevel=2)
    if SCENARIO_ANNOTATION in found:
        _scenario_table(archive, found[SCENARIO_ANNOTATION], data, places)
    for spec in data["instances"].values():
        if not spec["parameters"]:
            del spec["parameters"]

    def locate(field_path: tuple) -> str | None:
        for length in range(len(field_path), 0, -1):
            place = places.get(tuple(field_path[:length]))
            if place is not None:
                return place
        return None

    return ScenarioDocument(data, archive.path, archive.path.parent, locate)


# --------------------------------------------------------------------------- to a Scenario

def scenario_from_ssp(path: str | Path, overrides=(), algorithm: str | None = None,
                      extract_to: str | Path | None = None):
    """Read and resolve an SSP archive (its FMUs are the files it carries).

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
        ``origin`` is the archive, each instance's FMU the one extracted from it.

    Raises
    ------
    UserError
        One line naming the archive, the member and line, and the element.

    Warns
    -----
    SSPWarning
        An annotation quadcosim does not know, or a missing quadcosim annotation.
    """
    return resolve_scenario(parse_ssp(path, extract_to), overrides, PathResolver(), algorithm)


__all__ = ["parse_ssp", "scenario_from_ssp"]
