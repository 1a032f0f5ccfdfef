"""``quadcosim export-ssp``: write a scenario as an SSP 1.0 archive (docs/interop.md).

The archive holds ``SystemStructure.ssd`` (components, connectors, connections, units,
default experiment, quadcosim's multi-rate and scenario annotations), one ``.ssv`` parameter
set per instance with parameters, and the FMUs under ``resources/``. Bad input is a one-line
error and exit code 2 (handled by ``quadcosim.cli``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: export_ssp's connector modes (quadcosim.interop.export.CONNECTOR_MODES).
CONNECTOR_MODES = ("all", "connected")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path,
                        help="scenario file (TOML, or an .ssp archive to re-export)")
    parser.add_argument("-o", "--output", type=Path, metavar="FILE.ssp",
                        help="archive to write (default: <scenario name>.ssp in the working "
                             "folder)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="INST.VAR=VALUE",
                        help="override a parameter or a top-level field before exporting "
                             "(as for 'quadcosim run'); repeatable")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                        help="master algorithm written into the multi-rate annotation")
    parser.add_argument("--connectors", choices=CONNECTOR_MODES, default="all",
                        help="'all' (default): every input, output and parameter of each FMU; "
                             "'connected': leave out unconnected inputs (needed by FMPy "
                             "0.3.32's SSP simulation, see docs/interop.md)")


def main(args: argparse.Namespace) -> int:
    from quadcosim.interop.export import export_ssp

    from .project import load

    scenario = load(args.scenario, args.overrides, args.algorithm)
    out = args.output if args.output is not None else Path(f"{scenario.name}.ssp")
    export_ssp(scenario, out, connectors=args.connectors)
    steps = ", ".join(f"{name} {inst.step:g} s" for name, inst in scenario.instances.items())
    print(f"wrote {out}: {len(scenario.instances)} components, {len(scenario.connections)} "
          f"connections, {len(scenario.events)} events (annotation), steps {steps}")
    return 0
