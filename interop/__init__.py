"""quadcosim.interop: SSP (System Structure and Parameterization) export and import.

- :func:`export_ssp` writes a scenario as an SSP 1.0 archive (``quadcosim export-ssp``);
- :func:`scenario_from_ssp` reads one back as the orchestrator's ``Scenario``, with the same
  signature as ``load_scenario`` (``quadcosim run X.ssp``).

Format and tool support: docs/interop.md.
"""

from .common import MULTIRATE_ANNOTATION, SCENARIO_ANNOTATION, SSPWarning
from .export import export_ssp
from .load import scenario_from_ssp

__all__ = ["MULTIRATE_ANNOTATION", "SCENARIO_ANNOTATION", "SSPWarning", "export_ssp",
           "scenario_from_ssp"]
