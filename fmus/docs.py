"""Documentation generated from the built FMUs, so that it cannot drift from what they declare.

* ``docs/fmus.md``: the interface tables between ``<!-- BEGIN GENERATED name -->`` and
  ``<!-- END GENERATED name -->`` (``name`` an FMU);
* ``docs/hosts.md``: the block ``host_requirements`` (what a host must provide);
* each FMU's ``documentation/index.html`` (FMI 2.0 §2.1), written by the build: the model
  description's facts, the FMU's equations and parameter ranges (``fmus/documentation/
  <FMU>.html``, written by hand), how a host steps it, the host requirements and the recorded
  build interpreter, the interface table.

A test checks that the committed Markdown is current; ``python -m
quadcosim.fmus.regenerate_docs`` rewrites it from freshly built FMUs.
"""

from __future__ import annotations

import html
import re
import zipfile
from pathlib import Path

from quadcosim.annotations import SAMPLED_DATA_ELEMENT, VENDOR_TOOL, sample_period_parameter

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "fmus.md"
HOSTS_DOC = ROOT / "docs" / "hosts.md"
FRAGMENTS = Path(__file__).resolve().parent / "documentation"
_BLOCK = re.compile(r"(<!-- BEGIN GENERATED (\w+) -->\n).*?(<!-- END GENERATED \2 -->)", re.S)

# What a host must provide; Markdown with **strong** and `code` only (rendered to HTML too).
HOST_REQUIREMENTS = (
    "**Platform**: Linux x86-64 (`binaries/linux64/`); no other platform is built.",
    "**Python**: the FMU runs Python code (pythonfmu). A host that runs Python itself (FMPy, "
    "libcosimpy, ecospy, a Python tool) lends it its interpreter, which needs Python 3.11 or "
    "later with numpy installed (tested with the build's).",
    "**Hosts without Python** (C/C++/Java masters, `ecos simulate`, commercial tools): the FMU "
    "binary brings up the Python it was built with (libpython, prefix and module search path "
    "recorded in `resources/quadcosim_python.txt`), so it runs unmodified on the build "
    "machine: no `LD_PRELOAD`, `PYTHONHOME` or `PYTHONPATH`.",
    "**Another machine**: the recorded interpreter must exist there, or "
    "`QUADCOSIM_FMU_PYTHON` must name a python executable of the same version with a shared "
    "libpython (Debian's python3 with its `libpython3.X` package has one; a Python built from "
    "source needs `--enable-shared`) and numpy installed (`pip install numpy`); the FMU asks "
    "that executable for its libpython, prefix "
    "and `sys.path`. `daqp` is needed only for the E-SSPC's `constrained = true`. quadcosim "
    "itself is not needed: the FMU carries its code.",
    "**Failure**: if no usable Python is found, `fmi2Instantiate` returns NULL and logs one "
    "fmi2Fatal message naming what it looked for.",
    "**Communication step**: each FMU's `DefaultExperiment` step (1 ms) is the step for a "
    "single-rate master; the controllers sample internally at their `sample_time` (any step "
    "that divides it works, others are fmi2Error).",
    "**Instances**: any number per process; instantiate, free, delete the extracted folder and "
    "instantiate again, in any order of the three FMUs.",
)


def _md_to_html(text: str) -> str:
    text = html.escape(text, quote=False)
    text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", text)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", text)


def host_requirements_markdown() -> str:
    """:data:`HOST_REQUIREMENTS` as a Markdown list, one ``* `` item per line: the generated
    block ``host_requirements`` of docs/hosts.md."""
    return "".join(f"* {item}\n" for item in HOST_REQUIREMENTS)


def interface_rows(fmu: Path) -> tuple[object, list[tuple[str, ...]]]:
    """The model description of ``fmu`` and one row per variable: name, causality,
    variability, type, unit, start, description.

    Parameters
    ----------
    fmu : path
        A built ``.fmu`` file.

    Returns
    -------
    (fmpy.model_description.ModelDescription, list of tuples of 7 str)
        The model description as FMPy reads it, and the rows in its order of variables; the
        unit is the variable's or its declared type's, empty for none, as is the start.
    """
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    rows = []
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType else "") or ""
        start = "" if v.start is None else v.start
        rows.append((v.name, v.causality, v.variability, v.type, unit, str(start),
                     v.description or ""))
    return md, rows


def interface_table(fmu: Path) -> str:
    """Markdown table of every variable of ``fmu``: name, causality, variability, type, unit,
    start, description.

    Parameters
    ----------
    fmu : path
        A built ``.fmu`` file.

    Returns
    -------
    str
        The FMU's description, its default experiment and the table (:func:`interface_rows`),
        as in docs/fmus.md.
    """
    md, rows = interface_rows(fmu)
    lines = [f"*{md.description}*", "",
             f"Default experiment: step {md.defaultExperiment.stepSize} s, "
             f"stop {md.defaultExperiment.stopTime} s. "
             f"Outputs change only in `fmi2DoStep` (no direct feed-through).", "",
             "| name | causality | variability | type | unit | start | description |",
             "|---|---|---|---|---|---|---|"]
    for name, *rest in rows:
        lines.append(f"| `{name}` | " + " | ".join(rest) + " |")
    return "\n".join(lines) + "\n"


def _recorded_python(record: str) -> list[str]:
    facts: dict[str, list[str]] = {}
    for line in record.splitlines():
        key, _, value = line.partition("=")
        facts.setdefault(key, []).append(value)
    one = {k: v[0] for k, v in facts.items()}
    return [f"Python {one['version']}: `{one['executable']}`",
            f"libpython: `{one['library'] or '(none: not loadable by a host without Python)'}`",
            f"prefix `{one['prefix']}`, base prefix `{one['base_prefix']}`",
            "module search path: " + ", ".join(f"`{p}`" for p in facts.get("path", []))]


def _model_description(fmu: Path) -> bytes:
    fmu = Path(fmu)
    if fmu.is_dir():
        return (fmu / "modelDescription.xml").read_bytes()
    with zipfile.ZipFile(fmu) as zf:
        return zf.read("modelDescription.xml")


def fmu_documentation(fmu: Path, python_record: str | None = None,
                      requirements: tuple[str, ...] = HOST_REQUIREMENTS) -> str:
    """``documentation/index.html`` of a built FMU (see the module docstring).

    Parameters
    ----------
    fmu : path
        The FMU (its modelDescription.xml is final): a pythonfmu FMU as pythonfmu built it, or
        the folder of a native FMU (FMI 2.0 or 3.0) before it is zipped.
    python_record : str or None
        The build interpreter's description (``resources/quadcosim_python.txt``) of a
        pythonfmu FMU; None for an FMU that runs no Python.
    requirements : tuple of str
        What a host must provide, Markdown items (default :data:`HOST_REQUIREMENTS`, the
        pythonfmu FMUs').
    """
    md, rows = interface_rows(fmu)
    period = sample_period_parameter(_model_description(fmu))
    model = re.sub(r"<!--.*?-->\s*", "", (FRAGMENTS / f"{md.modelName}.html").read_text(
        encoding="utf-8"), flags=re.S)  # the notes for maintainers stay in the repository
    step = md.defaultExperiment.stepSize
    fmi3 = md.fmiVersion.startswith("3")
    do_step = "fmi3DoStep" if fmi3 else "fmi2DoStep"
    if fmi3:
        annotation = (f"&lt;Annotations&gt;&lt;Annotation type=\"{VENDOR_TOOL}\"&gt;"
                      f"&lt;{SAMPLED_DATA_ELEMENT} periodParameter=\"{period}\"/&gt;")
    else:
        annotation = (f"&lt;VendorAnnotations&gt;&lt;Tool name=\"{VENDOR_TOOL}\"&gt;"
                      f"&lt;{SAMPLED_DATA_ELEMENT} periodParameter=\"{period}\"/&gt;")
    if period:
        stepping = (f"Sampled-data controller: it samples its inputs at t0 + k·T with T = "
                    f"<code>{period}</code> and holds its outputs in between, whatever the "
                    f"communication step h, as long as h divides T. Step it at the default "
                    f"{step} s like the plant: a master that steps it at h = T publishes its "
                    f"outputs only at the end of that step, one period late. The model "
                    f"description says so for generic masters: "
                    f"<code>{annotation}</code>.")
    else:
        stepping = (f"Continuous model integrated inside <code>{do_step}</code>; step it at "
                    f"the default {step} s (or any step: it takes equal integration steps of "
                    f"at most its internal step).")
    table = "\n".join("<tr>" + "".join(f"<td>{html.escape(cell)}</td>" for cell in row)
                      + "</tr>" for row in rows)
    requirements = "\n".join(f"<li>{_md_to_html(item)}</li>" for item in requirements)
    if python_record is None:
        recorded = ""
    else:
        recorded = ("<p>Recorded at build time (<code>resources/quadcosim_python.txt</code>):"
                    "</p>\n<ul>\n" + "\n".join(f"<li>{_md_to_html(item)}</li>" for item in
                                              _recorded_python(python_record)) + "\n</ul>\n")
    token = "instantiation token" if fmi3 else "GUID"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{html.escape(md.modelName)}</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; line-height: 1.4; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #bbb; padding: 0.2em 0.5em; }}
code {{ background: #f3f3f3; }}
</style>
</head>
<body>
<h1>{html.escape(md.modelName)}</h1>
<p>{html.escape(md.description)}</p>
<p>FMI {md.fmiVersion} co-simulation; model identifier
<code>{md.coSimulation.modelIdentifier}</code>; version {html.escape(md.version or '')};
{token} <code>{md.guid}</code>; generated by {html.escape(md.generationTool or '')}.</p>
<h2>Model</h2>
{model}
<h2>Stepping</h2>
<p>Default experiment: start {md.defaultExperiment.startTime} s, stop
{md.defaultExperiment.stopTime} s, step {step} s. {stepping} Outputs change only in
<code>{do_step}</code> (no direct feed-through). The FMU state can be got, set and serialised.
</p>
<h2>Host requirements</h2>
<ul>
{requirements}
</ul>
{recorded}<h2>Interface</h2>
<table>
<tr><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>start</th>
<th>description</th></tr>
{table}
</table>
</body>
</html>
"""


def render(text: str, fmus: dict[str, Path]) -> str:
    """``text`` with every generated block rewritten (FMU interface tables, host
    requirements).

    Parameters
    ----------
    text : str
        A Markdown document with ``<!-- BEGIN GENERATED name -->`` …
        ``<!-- END GENERATED name -->`` blocks (docs/fmus.md, docs/hosts.md).
    fmus : dict
        FMU name → path of the built ``.fmu`` file, for the blocks named after an FMU.

    Returns
    -------
    str
        The document with each block's body regenerated, the rest unchanged.
    """
    def block(match):
        name = match.group(2)
        body = host_requirements_markdown() if name == "host_requirements" else \
            interface_table(fmus[name])
        return match.group(1) + body + match.group(3)

    return _BLOCK.sub(block, text)
