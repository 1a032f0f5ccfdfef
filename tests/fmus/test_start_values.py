"""Each FMU's modelDescription.xml states the start values the FMU really uses, exactly.

pythonfmu writes Real start values with 16 significant digits, which does not always read
back as the same float (0.0084 became 0.008399999999999999); a host that sets every
parameter from the model description (an SSP exporter, FMPy's apply_default_start_values)
would then run another vehicle. quadcosim writes the shortest exact form.
"""

from __future__ import annotations

import importlib

import pytest
from fmpy import read_model_description

from quadcosim.fmus.build import FMUS


@pytest.mark.parametrize("name", sorted(FMUS))
def test_model_description_start_values_are_the_fmus_own(name, project_fmus):
    adapter = getattr(importlib.import_module(f"quadcosim.fmus.{FMUS[name]}"), name)
    declared = {v.name: v.start for v in adapter.VARIABLES if v.start is not None}
    described = {v.name: v.start for v in read_model_description(
        str(project_fmus[name])).modelVariables if v.start is not None}
    for variable, start in declared.items():
        text = described[variable]
        if isinstance(start, bool):
            assert text in ("true", "false") and (text == "true") == start, variable
        elif isinstance(start, float):
            assert float(text) == start, f"{variable}: {text} reads back as {float(text)!r}, " \
                                         f"the FMU uses {start!r}"
        else:
            assert str(text) == str(start), variable
