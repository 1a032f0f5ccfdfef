"""quadcosim.interop: SSP (System Structure and Parameterization) export and import.

- :func:`export_ssp` writes a resolved scenario as an SSP 1.0 archive (``quadcosim
  export-ssp``);
- :func:`parse_ssp` reads one as scenario data (a ``ScenarioDocument``, like a TOML file),
  :func:`scenario_from_ssp` resolves it with the FMUs it carries (``quadcosim run X.ssp``).

Format and tool support: docs/interop.md.
"""

from .common import MULTIRATE_ANNOTATION, SCENARIO_ANNOTATION, SSPWarning
from .export import export_ssp
from .load import parse_ssp, scenario_from_ssp

__all__ = ["MULTIRATE_ANNOTATION", "SCENARIO_ANNOTATION", "SSPWarning", "export_ssp",
           "parse_ssp", "scenario_from_ssp"]
