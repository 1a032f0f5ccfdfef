"""Each FMU's documentation/index.html (FMI 2.0 §2.1): generated from the model description,
with the stated parameter ranges enforced by the FMU itself."""

from __future__ import annotations

import html
import re
import zipfile
from html.parser import HTMLParser

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from quadcosim.fmus.build import DOCUMENTATION, FMUS, PYTHON_RECORD
from quadcosim.fmus.docs import HOST_REQUIREMENTS


class _Page(HTMLParser):
    """The table rows of a page and their data-* attributes."""

    def __init__(self):
        super().__init__()
        self.rows: list[list[str]] = []
        self.ranges: list[dict[str, str]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
            data = {k[5:]: v for k, v in attrs if k.startswith("data-")}
            if data:
                self.ranges.append(data)
        elif tag == "td":
            self._cell = []

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.rows[-1].append("".join(self._cell))
            self._cell = None


def page(fmu) -> str:
    with zipfile.ZipFile(fmu) as zf:
        return zf.read(DOCUMENTATION).decode()


@pytest.mark.parametrize("name", sorted(FMUS))
def test_documentation_states_the_model_description(fmus, name):
    md = read_model_description(str(fmus[name]))
    text = page(fmus[name])
    parsed = _Page()
    parsed.feed(text)
    interface = [row for row in parsed.rows if len(row) == 7]
    assert [row[0] for row in interface] == [v.name for v in md.modelVariables]
    assert [row[1] for row in interface] == [v.causality for v in md.modelVariables]
    assert f"<p>{html.escape(md.description)}</p>" in text and md.guid in text
    assert f"step {md.defaultExperiment.stepSize} s" in text
    assert "<h2>Host requirements</h2>" in text
    assert all(item.split("**")[1] in text for item in HOST_REQUIREMENTS)
    record = zipfile.ZipFile(fmus[name]).read(PYTHON_RECORD).decode()
    executable = re.search(r"^executable=(.*)$", record, re.M)[1]
    assert f"<code>{executable}</code>" in text
    sampled = 'periodParameter="sample_time"' in text
    assert sampled == (name != "QuadrotorPlant")


@pytest.mark.parametrize("name", sorted(FMUS))
def test_documented_parameter_ranges_are_what_the_fmu_enforces(Instance, fmus, name):
    """Every row of the documented range table: a value outside the range is fmi2Error with
    a message naming the parameter (when set if not finite, else at the end of
    initialisation); the defaults (inside every range) initialise."""
    parsed = _Page()
    parsed.feed(page(fmus[name]))
    assert parsed.ranges, "no parameter ranges documented"
    default = Instance(fmus[name]).init()
    assert default.errors() == []
    default.free()
    for row in parsed.ranges:
        inst = Instance(fmus[name])
        variable = next(v for v in inst.md.modelVariables if v.name == row["parameter"])
        assert variable.causality == "parameter"
        settings = dict(item.split("=") for item in filter(None, [row.get("with")]))
        values = {k: v == "true" for k, v in settings.items()}
        text = row["invalid"]
        values[variable.name] = {"Real": float, "Integer": int, "String": str}[variable.type](
            text)
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        with pytest.raises(FMICallException, match="status 3"):  # non-finite: at once
            inst.set(**values)
            inst.fmu.exitInitializationMode()
        stem = re.sub(r"_\d+$", "", variable.name)
        assert any(f"parameter '{stem}" in m for m in inst.errors()), (row, inst.errors())
        inst.free()
