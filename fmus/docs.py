"""Generate the FMU interface tables of ``docs/fmus.md`` from the built modelDescriptions.

The tables between ``<!-- BEGIN GENERATED name -->`` and ``<!-- END GENERATED name -->`` are
rewritten from the FMUs, so the documentation cannot drift from what the FMUs declare
(a test checks that the committed file is current). Run ``python -m quadcosim.fmus.docs``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from .build import DEFAULT_OUT, build_all

DOC = Path(__file__).resolve().parent.parent / "docs" / "fmus.md"
_BLOCK = re.compile(r"(<!-- BEGIN GENERATED (\w+) -->\n).*?(<!-- END GENERATED \2 -->)", re.S)


def interface_table(fmu: Path) -> str:
    """Markdown table of every variable of ``fmu``: name, causality, variability, type, unit,
    start, description."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    lines = [f"*{md.description}*", "",
             f"Default experiment: step {md.defaultExperiment.stepSize} s, "
             f"stop {md.defaultExperiment.stopTime} s. "
             f"Outputs change only in `fmi2DoStep` (no direct feed-through).", "",
             "| name | causality | variability | type | unit | start | description |",
             "|---|---|---|---|---|---|---|"]
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType else "") or ""
        start = "" if v.start is None else v.start
        lines.append(f"| `{v.name}` | {v.causality} | {v.variability} | {v.type} | {unit} | "
                     f"{start} | {v.description or ''} |")
    return "\n".join(lines) + "\n"


def render(text: str, fmus: dict[str, Path]) -> str:
    return _BLOCK.sub(lambda m: m.group(1) + interface_table(fmus[m.group(2)]) + m.group(3),
                      text)


def main() -> int:
    fmus = build_all(DEFAULT_OUT)
    DOC.write_text(render(DOC.read_text(), fmus))
    print(f"updated {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
