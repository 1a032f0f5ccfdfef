"""``quadcosim report``: the linear stability report of a scenario (Markdown or HTML + JSON).

Only the built-in paper scenario is supported for now; scenario files are being defined by
the orchestrator (``scenarios/*.toml``) and will be read here once their format is fixed.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from quadcosim.errors import UserError

BUILTIN_SCENARIOS = ("paper",)
DEFAULT_OUT = Path("results/report")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", default="paper",
                        help="built-in scenario name ('paper', the default) or a scenario "
                             "file (not supported yet)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help=f"output directory (default {DEFAULT_OUT}/)")
    parser.add_argument("--format", choices=("md", "html"), default="md",
                        help="report format: Markdown with PNG files, or one self-contained "
                             "HTML file with the images embedded (default md)")
    parser.add_argument("--thrust", type=float, metavar="U1",
                        help="operating-point thrust of the E-SSPC error models in N, > 0 "
                             "(default m·g, hover)")
    parser.add_argument("--tilt", type=float, default=0.0, metavar="DEG",
                        help="operating-point tilt (roll) in degrees, within (−90, 90) "
                             "(default 0)")
    parser.add_argument("--gamma", type=float, metavar="GAMMA",
                        help="design attenuation level of the H∞ loop, > ω_u (default 1)")
    parser.add_argument("--tilt-limit", type=float, default=80.0, metavar="DEG",
                        help="largest tilt of the envelope grid in degrees, in (0, 90) "
                             "(default 80)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def resolve_scenario(name: str) -> str:
    """The built-in scenario named ``name``, or a UserError that says why not.

    Parameters
    ----------
    name : str
        The scenario argument: a built-in name (``paper``) or a path.
    """
    if name in BUILTIN_SCENARIOS:
        return name
    path = Path(name)
    if not path.exists():
        raise UserError(f"{name}: no such scenario (built-in: {', '.join(BUILTIN_SCENARIOS)}; "
                        "or give the path of an existing scenario file)")
    raise UserError(f"{name}: scenario files are not supported by 'report' yet; use the "
                    "built-in scenario 'paper'")


def _operating_point(args, esspc):
    from .esspc_loops import OperatingPoint

    thrust = esspc.m * esspc.g if args.thrust is None else args.thrust
    if not (math.isfinite(thrust) and thrust > 0):
        raise UserError(f"--thrust must be a finite thrust > 0 N, got {thrust:g}")
    if not (math.isfinite(args.tilt) and abs(args.tilt) < 90.0):
        raise UserError(f"--tilt must be within (-90, 90) degrees, got {args.tilt:g} "
                        "(at ±90° the height loop loses its input)")
    return OperatingPoint(U1=thrust, phi=math.radians(args.tilt))


def main(args: argparse.Namespace) -> int:
    from quadcosim.fileio import check_output_folder
    from quadcosim.models.closed_loop import ClosedLoopConfig

    from .attitude import DEFAULT_GAMMA
    from .report import ReportOptions, build_report, write_report

    check_output_folder(args.out)  # before the analysis, which takes a while
    scenario = resolve_scenario(args.scenario)
    config = ClosedLoopConfig()
    point = _operating_point(args, config.esspc)
    gamma = DEFAULT_GAMMA if args.gamma is None else args.gamma
    if not (math.isfinite(gamma) and gamma > config.hinf.wu):
        raise UserError(f"--gamma must exceed w_u = {config.hinf.wu:g}, got {gamma:g}")
    if not (math.isfinite(args.tilt_limit) and 0.0 < args.tilt_limit < 90.0):
        raise UserError(f"--tilt-limit must be within (0, 90) degrees, got {args.tilt_limit:g}")
    options = ReportOptions(scenario=scenario, config=config, point=point, gamma=gamma,
                            tilt_limit=math.radians(args.tilt_limit),
                            progress=not args.no_progress)
    report = build_report(options)
    written = write_report(report, args.out, args.format)
    for verdict in report.data["verdicts"]:
        print(f"{verdict['verdict']:4s}  {verdict['loop']}: {verdict['value']}")
    print(f"wrote {written[-2]} and {written[-1]} ({len(written) - 2} figures) in {args.out}")
    return 0
