"""``quadcosim export-ssp``: write a scenario as an SSP 1.0 archive (docs/interop.md).

The archive holds ``SystemStructure.ssd`` (components, connectors, connections, units,
default experiment, quadcosim's multi-rate and scenario annotations), one ``.ssv`` parameter
set per instance with parameters, and the FMUs under ``resources/``
(:func:`quadcosim.export_ssp` of :func:`quadcosim.load_scenario`). Bad input is a one-line
error and exit code 2 (handled by ``quadcosim.cli``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .cli import add_fmus_argument

#: export_ssp's connector modes (quadcosim.interop.export.CONNECTOR_MODES).
CONNECTOR_MODES = ("all", "connected")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario",
                        help="scenario file (TOML, or an .ssp archive to re-export), or the "
                             "name of a packaged scenario ('quadcosim scenarios')")
    parser.add_argument("-o", "--output", type=Path, metavar="FILE.ssp",
                        help="archive to write (default: <scenario name>.ssp in the working "
                             "folder)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="INST.VAR=VALUE",
                        help="override a parameter or a top-level field before exporting "
                             "(as for 'quadcosim run'); repeatable")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                        help="master algorithm written into the multi-rate annotation")
    add_fmus_argument(parser)
    parser.add_argument("--connectors", choices=CONNECTOR_MODES, default="all",
                        help="'all' (default): every input, output and parameter of each FMU; "
                             "'connected': leave out unconnected inputs (needed by FMPy "
                             "0.3.32's SSP simulation, see docs/interop.md)")


def main(args: argparse.Namespace) -> int:
    from quadcosim.api import export_ssp, load_scenario
    from quadcosim.errors import UserError

    if args.fmus == "native-fmi3":  # refused before any FMI 3.0 FMU is built for nothing
        raise UserError("--fmus native-fmi3: an SSP 1.0 archive holds FMI 1.0 and 2.0 FMUs "
                        "only (FMI 3.0 came with SSP 2.0; libcosim and FMPy's SSP master do not "
                        "run FMI 3.0 FMUs); --fmus native exports the same native models as "
                        "FMI 2.0")
    scenario = load_scenario(args.scenario, args.overrides, algorithm=args.algorithm,
                             fmus=args.fmus)
    out = export_ssp(scenario, args.output, connectors=args.connectors)
    steps = ", ".join(f"{name} {inst.step:g} s" for name, inst in scenario.instances.items())
    print(f"wrote {out}: {len(scenario.instances)} components, {len(scenario.connections)} "
          f"connections, {len(scenario.events)} events (annotation), steps {steps}")
    return 0
