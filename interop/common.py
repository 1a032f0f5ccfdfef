"""What the SSP export and import share: namespaces, annotation types, schema validation.

The SSP 1.0 XML Schemas are FMPy's copies (``fmpy/ssp/schema/``, the normative
Modelica Association files), so that nothing is vendored twice and a validation here is the
one FMPy's own SSP reader performs.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from quadcosim.errors import UserError

SSD_NAME = "SystemStructure.ssd"
SSP_VERSION = "1.0"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    # quadcosim's own annotation content (docs/interop.md); not a fetchable URL on purpose.
    "qc": "urn:quadcosim:ssp-annotations:1",
}
# Annotation types (reverse domain notation, as SSP asks) that quadcosim writes and reads.
MULTIRATE_ANNOTATION = "org.quadcosim.multirate"
SCENARIO_ANNOTATION = "org.quadcosim.scenario"
KNOWN_ANNOTATIONS = (MULTIRATE_ANNOTATION, SCENARIO_ANNOTATION)
# The Open Simulation Platform's SSP annotations (libcosim's ssp_parser.cpp, ecos' ssp.cpp):
# written for those hosts; the multi-rate annotation carries the same steps for quadcosim.
OSP_ANNOTATION = "com.opensimulationplatform"
OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"
#: The SSP connector kinds we write and read, each the FMU causality of the same name.
CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter")
SSV_MIME_TYPE = "application/x-ssp-parameter-set"
SCHEMA_FILES = {"ssd": "SystemStructureDescription.xsd",
                "ssv": "SystemStructureParameterValues.xsd"}


class SSPWarning(UserWarning):
    """Something in an SSP archive that quadcosim ignores (e.g. an unknown annotation)."""


def q(prefix: str, tag: str) -> str:
    """Clark notation ``{namespace}tag`` of ``prefix:tag``.

    Parameters
    ----------
    prefix : str
        A key of :data:`NS` (``ssd``, ``ssc``, ``ssv``, ``ssm`` or ``qc``).
    tag : str
        Local element or attribute name, e.g. ``Component``.
    """
    return f"{{{NS[prefix]}}}{tag}"


def schema_dir() -> Path:
    """FMPy's folder of the SSP 1.0 XSD files."""
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


@cache
def _schema(kind: str):
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(schema_dir() / SCHEMA_FILES[kind])))


def schema_errors(root, kind: str) -> list[str]:
    """Violations of the SSP 1.0 schema, each ``line N: message``; empty when valid.

    Parameters
    ----------
    root : lxml.etree._Element
        Root of an ``.ssd`` (``kind='ssd'``) or ``.ssv`` (``kind='ssv'``) document.
    kind : str
        ``ssd`` or ``ssv``.
    """
    schema = _schema(kind)
    if schema.validate(root):
        return []
    return [f"line {e.line}: {' '.join(e.message.split())}" for e in schema.error_log]


def format_real(value: float) -> str:
    """A float as xs:double text that reads back to the same binary value (repr).

    Parameters
    ----------
    value : float
        The number, in whatever unit the attribute declares (converted by ``float``).
    """
    return repr(float(value))


def require_lxml(what: str) -> None:
    """lxml is FMPy's own dependency; say so clearly if it is missing anyway.

    Parameters
    ----------
    what : str
        The task that needs lxml, for the message (e.g. ``"export-ssp"``).

    Raises
    ------
    UserError
        lxml cannot be imported.
    """
    try:
        import lxml  # noqa: F401
    except ImportError:
        raise UserError(f"{what} needs lxml (a dependency of FMPy), which is not "
                        f"installed") from None
