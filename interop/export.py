"""Export a resolved scenario as an SSP 1.0 archive (``.ssp``).

What goes where (docs/interop.md):

- ``SystemStructure.ssd``: one ``ssd:Component`` per instance (``source`` =
  ``resources/<file>.fmu``), its connectors with kind and type (``ssc:Real`` with the FMU's
  unit, ``ssc:Integer`` …), the units, the connections, ``ssd:DefaultExperiment``
  (start and stop time), and in the default experiment two annotations:
  ``org.quadcosim.multirate`` (base step, each component's step, ratio and sampled-data flag,
  master algorithm and order) and ``org.quadcosim.scenario`` (events, recording, metrics,
  output folder, provenance) — what SSP 1.0 has no field for;
- for other masters, the Open Simulation Platform's step-size annotations, which libcosim's
  and ecos' SSP readers take: ``com.opensimulationplatform`` ``osp:FixedStepAlgorithm
  baseStepSize`` in the default experiment (the base step) and, on a component that must
  step at another rate, ``osp:StepSizeHint``. A standard master exchanges every output at the
  end of its step, so a sampled-data FMU that samples internally (one that declares the
  quadcosim ``SampledData`` vendor annotation) is hinted at the base step, not at its sample
  time: stepped at T, its outputs would arrive one period late (docs/hosts.md).
- ``resources/<instance>.ssv``: the instance's parameter values (``ssv:ParameterSet`` with
  bare names), bound by the component's ``ssd:ParameterBinding``.
- ``resources/*.fmu``: the FMUs, byte for byte: the files the scenario's instances were
  resolved to, whichever flavour they are (``quadcosim export-ssp --fmus``). SSP 1.0 is a
  standard of FMI 1.0 and 2.0 FMUs (FMI 3.0 came with SSP 2.0; libcosim and FMPy's SSP master
  do not run FMI 3.0 FMUs), so an FMI 3.0 FMU is refused (:func:`check_fmi_versions`).

Both XML files are validated against the SSP 1.0 schemas before the archive is written. The
archive is deterministic (fixed zip timestamps, no generation date), so exporting the same
scenario twice gives the same bytes.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path

from quadcosim.errors import UserError
from quadcosim.fileio import check_output_file

from .common import (
    CONNECTOR_KINDS,
    FMU_MIME_TYPE,
    MULTIRATE_ANNOTATION,
    NS,
    OSP_ANNOTATION,
    OSP_NAMESPACE,
    SCENARIO_ANNOTATION,
    SSD_NAME,
    SSP_VERSION,
    format_real,
    q,
    require_lxml,
    schema_errors,
)

CONNECTOR_MODES = ("all", "connected")
# Zip timestamp of every member: a fixed date makes the archive reproducible.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


#: What XML 1.0 cannot hold: control characters (but tab, newline, carriage return), lone
#: surrogates and U+FFFE/U+FFFF.
_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _xml_string(value: str, field: str) -> str:
    """``value`` if an XML attribute can hold it, else a UserError naming ``field``."""
    bad = _NOT_XML.search(value)
    if bad is not None:
        raise UserError(f"export-ssp: {field}: {value!r} holds {bad.group()!r}, a character "
                        f"XML 1.0 cannot hold")
    return value


def _text(value) -> str:
    """A parameter value as SSV attribute text (xs:double, xs:int, xs:boolean, string)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return format_real(value)
    return str(value)


#: The FMI versions an SSP 1.0 component of type application/x-fmu-sharedlibrary can be.
SSP_FMI_VERSIONS = ("1.0", "2.0")


def check_fmi_versions(scenario) -> None:
    """Refuse a scenario with an FMU an SSP 1.0 archive cannot hold (FMI 3.0).

    Parameters
    ----------
    scenario : Scenario
        A resolved scenario.

    Raises
    ------
    UserError
        Naming the first instance whose FMU is not FMI 1.0 or 2.0, and its version.
    """
    for inst in scenario.instances.values():
        version = inst.fmu.fmi_version  # read with the description (orchestrator.fmu)
        if version not in SSP_FMI_VERSIONS:
            raise UserError(f"export-ssp: instances.{inst.name}.fmu: {inst.fmu.path} is an FMI "
                            f"{version} FMU; an SSP 1.0 archive holds FMI 1.0 and 2.0 FMUs only "
                            f"(FMI 3.0 needs SSP 2.0); export FMI 2.0 FMUs (--fmus native or "
                            f"pythonfmu)")


def _fmu_members(scenario) -> dict[Path, str]:
    """.fmu file → archive member ``resources/<name>.fmu`` (instances sharing a file share
    the member; different files with one name get a numeric suffix)."""
    members: dict[Path, str] = {}
    for inst in scenario.instances.values():
        path = Path(inst.fmu.path).resolve()
        if path in members:
            continue
        stem, candidate, n = path.stem, f"resources/{path.name}", 1
        while candidate in members.values():
            n += 1
            candidate = f"resources/{stem}-{n}.fmu"
        members[path] = candidate
    return members


def _type_element(parent, variable, units_used: dict[str, object], unit_definitions: dict):
    from lxml import etree

    kind = "Integer" if variable.type == "Enumeration" else variable.type
    element = etree.SubElement(parent, q("ssc", kind))
    if variable.type == "Real" and variable.unit:
        element.set("unit", variable.unit)
        if variable.unit in unit_definitions:
            units_used.setdefault(variable.unit, unit_definitions[variable.unit])
    return element


def _connector_variables(inst, connected_inputs: Mapping, mode: str):
    """The instance's variables that become connectors, in model-description order."""
    chosen = []
    for var in inst.variables.values():
        kind = var.causality
        if kind not in CONNECTOR_KINDS:
            continue
        if mode == "connected" and kind == "input" and (inst.name, var.name) \
                not in connected_inputs:
            continue
        chosen.append((kind, var))
    return chosen


def _annotation(parent, annotation_type: str):
    from lxml import etree

    annotation = etree.SubElement(parent, q("ssc", "Annotation"))
    annotation.set("type", annotation_type)
    return annotation


def _multirate(parent, scenario) -> None:
    from lxml import etree

    content = etree.SubElement(_annotation(parent, MULTIRATE_ANNOTATION), q("qc", "MultiRate"),
                               version="1", baseStep=format_real(scenario.base_step),
                               algorithm=scenario.algorithm)
    if scenario.order is not None:
        content.set("order", " ".join(scenario.order))
    for inst in scenario.instances.values():
        etree.SubElement(content, q("qc", "Component"), name=inst.name,
                         step=format_real(inst.step), ratio=str(inst.ratio),
                         sampledData="true" if inst.sampled_data else "false")


def standard_master_step(inst, base_step: float) -> float:
    """The communication step a standard single-rate master should give an instance (s).

    Parameters
    ----------
    inst : Instance
        The scenario's instance.
    base_step : float
        The scenario's base step (s).

    Notes
    -----
    An FMU that declares the ``SampledData`` vendor annotation samples at its sample time
    inside any step that divides it: the base step, so that its outputs are exchanged when
    they change. Any other FMU: its scenario step.
    """
    return base_step if inst.fmu.sample_period_parameter is not None else inst.step


def _osp_element(parent, tag: str, **attributes):
    from lxml import etree

    annotation = _annotation(etree.SubElement(parent, q("ssd", "Annotations")), OSP_ANNOTATION)
    return etree.SubElement(annotation, f"{{{OSP_NAMESPACE}}}{tag}", **attributes)


def _scenario_annotation(parent, scenario) -> None:
    from lxml import etree

    content = etree.SubElement(_annotation(parent, SCENARIO_ANNOTATION), q("qc", "Scenario"),
                               version="1")
    if scenario.out is not None:
        content.set("out", str(scenario.out))
    events = etree.SubElement(content, q("qc", "Events"))
    for event in scenario.events:
        etree.SubElement(events, q("qc", "Event"), time=format_real(event.time),
                         variable=".".join(event.variable), action=event.action,
                         value=format_real(event.value), duration=format_real(event.duration),
                         label=event.label)
    recording = scenario.recording
    record = etree.SubElement(content, q("qc", "Record"),
                              interval=format_real(recording.every * scenario.base_step),
                              every=str(recording.every), format=recording.format,
                              plots="true" if recording.plots else "false")
    for instance, name in scenario.recording.variables:
        etree.SubElement(record, q("qc", "Variable"), name=f"{instance}.{name}")
    metrics = dict(scenario.options.get("metrics", {}))
    etree.SubElement(content, q("qc", "Metrics")).text = json.dumps(metrics, sort_keys=True)
    provenance = etree.SubElement(content, q("qc", "Provenance"),
                                  scenarioFile=str(scenario.origin))
    for item in scenario.overrides:  # already applied; kept to say where the values came from
        etree.SubElement(provenance, q("qc", "Override")).text = item


def _units(root_units, units_used: dict) -> None:
    from lxml import etree

    for name, definition in units_used.items():
        unit = etree.SubElement(root_units, q("ssc", "Unit"), name=name)
        base = etree.SubElement(unit, q("ssc", "BaseUnit"))
        for exponent in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
            if definition.get(exponent, 0):
                base.set(exponent, str(int(definition[exponent])))
        if definition.get("factor", 1.0) != 1.0:
            base.set("factor", format_real(definition["factor"]))
        if definition.get("offset", 0.0) != 0.0:
            base.set("offset", format_real(definition["offset"]))


def parameter_set_xml(name: str, parameters: dict, variables: dict) -> bytes:
    """An ``ssv:ParameterSet`` document with the values of ``parameters`` (bare names).

    Parameters
    ----------
    name : str
        Name of the parameter set (the instance name).
    parameters : dict
        FMU variable name → value (float, int, bool or str), as in ``Instance.parameters``.
    variables : dict of str to Variable
        The FMU's variables, for the declared types.
    """
    from lxml import etree

    root = etree.Element(q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
                         version=SSP_VERSION, name=name)
    params = etree.SubElement(root, q("ssv", "Parameters"))
    for pname, value in parameters.items():
        var_type = variables[pname].type
        kind = "Integer" if var_type == "Enumeration" else var_type
        parameter = etree.SubElement(params, q("ssv", "Parameter"), name=pname)
        etree.SubElement(parameter, q("ssv", kind),
                         value=_xml_string(_text(value), f"instances.{name}.parameters.{pname}"))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def system_structure_xml(scenario, fmu_members: dict[Path, str], ssv_members: dict[str, str],
                         connectors: str = "all") -> bytes:
    """The ``SystemStructure.ssd`` document of a resolved scenario (see the module notes).

    Parameters
    ----------
    scenario : Scenario
    fmu_members : dict of Path to str
        FMU file → its archive member.
    ssv_members : dict of str to str
        Instance → the archive member of its parameter set.
    connectors : str
        ``all`` or ``connected`` (see :func:`export_ssp`).
    """
    from lxml import etree

    # libcosim reads element names with their prefixes literally: keep ssd, ssc and osp
    nsmap = {"ssd": NS["ssd"], "ssc": NS["ssc"], "qc": NS["qc"], "osp": OSP_NAMESPACE}
    root = etree.Element(q("ssd", "SystemStructureDescription"), nsmap=nsmap,
                         version=SSP_VERSION, name=scenario.name)
    if scenario.description:
        root.set("description", _xml_string(scenario.description, "description"))
    root.set("generationTool", "quadcosim export-ssp")
    system = etree.SubElement(root, q("ssd", "System"), name=scenario.name)
    elements = etree.SubElement(system, q("ssd", "Elements"))
    connected_inputs = scenario.connected_inputs
    units_used: dict[str, object] = {}
    for inst in scenario.instances.values():
        component = etree.SubElement(elements, q("ssd", "Component"), name=inst.name,
                                     type=FMU_MIME_TYPE,
                                     source=fmu_members[Path(inst.fmu.path).resolve()])
        unit_definitions = inst.fmu.units
        chosen = _connector_variables(inst, connected_inputs, connectors)
        if chosen:
            box = etree.SubElement(component, q("ssd", "Connectors"))
            for kind, var in chosen:
                connector = etree.SubElement(box, q("ssd", "Connector"), name=var.name,
                                             kind=kind)
                _type_element(connector, var, units_used, unit_definitions)
        if inst.name in ssv_members:
            bindings = etree.SubElement(component, q("ssd", "ParameterBindings"))
            etree.SubElement(bindings, q("ssd", "ParameterBinding"),
                             source=ssv_members[inst.name])
        step = standard_master_step(inst, scenario.base_step)
        if step != scenario.base_step:  # without a hint, libcosim steps at the base step
            _osp_element(component, "StepSizeHint", value=format_real(step))
    if scenario.connections:
        box = etree.SubElement(system, q("ssd", "Connections"))
        for c in scenario.connections:
            etree.SubElement(box, q("ssd", "Connection"), startElement=c.source[0],
                             startConnector=c.source[1], endElement=c.target[0],
                             endConnector=c.target[1])
    if units_used:
        _units(etree.SubElement(root, q("ssd", "Units")), units_used)
    experiment = etree.SubElement(root, q("ssd", "DefaultExperiment"),
                                  startTime=format_real(scenario.start_time),
                                  stopTime=format_real(scenario.stop_time))
    annotations = etree.SubElement(experiment, q("ssd", "Annotations"))
    algorithm = etree.SubElement(_annotation(annotations, OSP_ANNOTATION),
                                 f"{{{OSP_NAMESPACE}}}Algorithm")
    etree.SubElement(algorithm, f"{{{OSP_NAMESPACE}}}FixedStepAlgorithm",
                     baseStepSize=format_real(scenario.base_step))
    _multirate(annotations, scenario)
    _scenario_annotation(annotations, scenario)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _check(document: bytes, kind: str, member: str) -> None:
    from lxml import etree

    errors = schema_errors(etree.fromstring(document), kind)
    if errors:  # a bug in this exporter, or a name/description XML cannot hold
        raise UserError(f"export-ssp: {member} is not valid against the SSP 1.0 schema "
                        f"({errors[0]}; {len(errors)} error(s))")


def export_ssp(scenario, out: str | Path, connectors: str = "all") -> Path:
    """Write a resolved scenario as an SSP 1.0 archive.

    Parameters
    ----------
    scenario : Scenario
        A resolved scenario (quadcosim.orchestrator.resolve_scenario; ``quadcosim export-ssp``
        loads files with quadcosim.paper.project.load).
    out : str or Path
        The ``.ssp`` file to write (replaced atomically if it exists).
    connectors : str
        ``all`` declares every input, output and parameter of each FMU as a connector;
        ``connected`` leaves out the inputs that no connection feeds (FMPy 0.3.32's SSP
        simulation wires such an input to the previous connection's source, see
        docs/interop.md).

    Returns
    -------
    Path
        The written archive.

    Raises
    ------
    UserError
        An output that is a folder, an FMU that is not FMI 1.0 or 2.0
        (:func:`check_fmi_versions`), or an XML document that does not validate.
    """
    require_lxml("export-ssp")
    if connectors not in CONNECTOR_MODES:
        raise UserError(f"export-ssp: connectors: expected one of {', '.join(CONNECTOR_MODES)}, "
                        f"got {connectors!r}")
    check_output_file(Path(out), "-o")
    check_fmi_versions(scenario)
    out = Path(out)
    fmu_members = _fmu_members(scenario)
    ssv_members = {name: f"resources/{name}.ssv" for name, inst in scenario.instances.items()
                   if inst.parameters}
    documents: dict[str, bytes] = {}
    for name, member in ssv_members.items():
        inst = scenario.instances[name]
        documents[member] = parameter_set_xml(name, inst.parameters, inst.variables)
        _check(documents[member], "ssv", member)
    ssd = system_structure_xml(scenario, fmu_members, ssv_members, connectors)
    _check(ssd, "ssd", SSD_NAME)

    out.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    os.close(handle)
    try:
        with zipfile.ZipFile(temporary, "w") as archive:
            _write(archive, SSD_NAME, ssd, zipfile.ZIP_DEFLATED)
            for member, document in documents.items():
                _write(archive, member, document, zipfile.ZIP_DEFLATED)
            for path, member in fmu_members.items():
                # An FMU is already a zip: store it as it is.
                _write(archive, member, path.read_bytes(), zipfile.ZIP_STORED)
        os.chmod(temporary, 0o644)
        os.replace(temporary, out)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return out


def _write(archive: zipfile.ZipFile, member: str, data: bytes, compression: int) -> None:
    info = zipfile.ZipInfo(member, date_time=_ZIP_DATE)
    info.compress_type = compression
    info.external_attr = 0o644 << 16
    archive.writestr(info, data)


__all__ = ["CONNECTOR_MODES", "OSP_ANNOTATION", "SSP_FMI_VERSIONS", "check_fmi_versions",
           "export_ssp", "parameter_set_xml", "standard_master_step",
           "system_structure_xml"]
