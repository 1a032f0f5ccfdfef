"""``quadcosim report [SCENARIO …]``: the linear stability report of a scenario (Markdown or
HTML + JSON).

The first scenario file is analysed (its E-SSPC, H∞ controller and plant, read through the
FMUs' own parameter mapping: quadcosim.paper.inprocess); the attitude loop's robustness cases
are the plant inertias of the other files. Default: ``scenarios/paper.toml`` with its ±20 %
inertia variants.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

#: Largest --thrust as a multiple of the hover thrust m g: beyond any thrust the vehicle can
#: produce, and the error models' matrices stay far from overflow.
MAX_THRUST_OVER_HOVER = 1000.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                        help="scenario file or packaged scenario's name to analyse, then "
                             "variant files whose plant inertia gives the attitude loop's "
                             "robustness cases (default: the paper's scenario and its ±20 %% "
                             "inertia variants)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output directory (default results/report/, in the user's data "
                             "folder outside a project folder)")
    parser.add_argument("--format", choices=("md", "html"), default="md",
                        help="report format: Markdown with PNG files, or one self-contained "
                             "HTML file with the images embedded (default md)")
    parser.add_argument("--thrust", type=float, metavar="U1",
                        help="operating-point thrust of the E-SSPC error models in N, "
                             "in (0, 1000 m·g] (default m·g, hover)")
    parser.add_argument("--tilt", type=float, default=0.0, metavar="DEG",
                        help="operating-point tilt (roll) in degrees, within (−90, 90) "
                             "(default 0)")
    parser.add_argument("--gamma", type=float, metavar="GAMMA",
                        help="design attenuation level of the H∞ loop, > ω_u (default 1)")
    parser.add_argument("--tilt-limit", type=float, default=80.0, metavar="DEG",
                        help="largest tilt of the envelope grid in degrees, in (0, 90) "
                             "(default 80)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _operating_point(args, esspc):
    from quadcosim.errors import UserError

    from .esspc_loops import OperatingPoint

    hover = esspc.m * esspc.g
    thrust = hover if args.thrust is None else args.thrust
    if not (math.isfinite(thrust) and 0 < thrust <= MAX_THRUST_OVER_HOVER * hover):
        raise UserError(f"--thrust must be a thrust in (0, {MAX_THRUST_OVER_HOVER * hover:g}] N "
                        f"(at most {MAX_THRUST_OVER_HOVER:g} m g), got {thrust:g}")
    if not (math.isfinite(args.tilt) and abs(args.tilt) < 90.0):
        raise UserError(f"--tilt must be within (-90, 90) degrees, got {args.tilt:g} "
                        "(at ±90° the height loop loses its input)")
    return OperatingPoint(U1=thrust, phi=math.radians(args.tilt))


def variant_label(nominal, plant) -> str:
    """``inertia +20%`` for a plant whose inertia is the nominal one scaled, else its values.

    Parameters
    ----------
    nominal, plant : QuadrotorParameters
        The analysed scenario's plant and a variant's.
    """
    scales = [getattr(plant, a) / getattr(nominal, a) for a in ("Ixx", "Iyy", "Izz")]
    if max(scales) - min(scales) < 1e-12:
        return f"inertia {round(100 * (scales[0] - 1)):+d}%"
    return "inertia " + ", ".join(f"{getattr(plant, a):g}" for a in ("Ixx", "Iyy", "Izz"))


def main(args: argparse.Namespace) -> int:
    from quadcosim.errors import UserError
    from quadcosim.fileio import check_output_folder
    from quadcosim.paper.catalogue import find
    from quadcosim.paper.inprocess import DEFAULT_SCENARIOS, closed_loop_config
    from quadcosim.paper.project import load
    from quadcosim.places import results_root

    from .attitude import DEFAULT_GAMMA
    from .report import ReportOptions, build_report, write_report

    out = args.out if args.out is not None else results_root() / "report"
    check_output_folder(out)  # before the analysis, which takes a while
    paths = [find(p) for p in args.scenarios or DEFAULT_SCENARIOS]
    scenario = load(paths[0])
    config = closed_loop_config(scenario)
    variants = {}
    for path in paths[1:]:
        plant = closed_loop_config(load(path)).plant
        variants[variant_label(config.plant, plant)] = (plant.Ixx, plant.Iyy, plant.Izz)
    point = _operating_point(args, config.esspc)
    gamma = DEFAULT_GAMMA if args.gamma is None else args.gamma
    if not (math.isfinite(gamma) and gamma > config.hinf.wu):
        raise UserError(f"--gamma must exceed w_u = {config.hinf.wu:g}, got {gamma:g}")
    if not (math.isfinite(args.tilt_limit) and 0.0 < args.tilt_limit < 90.0):
        raise UserError(f"--tilt-limit must be within (0, 90) degrees, got {args.tilt_limit:g}")
    options = ReportOptions(scenario=scenario.name, config=config, variants=variants,
                            point=point, gamma=gamma, tilt_limit=math.radians(args.tilt_limit),
                            progress=not args.no_progress)
    report = build_report(options)
    written = write_report(report, out, args.format)
    for verdict in report.data["verdicts"]:
        print(f"{verdict['verdict']:4s}  {verdict['loop']}: {verdict['value']}")
    print(f"wrote {written[-2]} and {written[-1]} ({len(written) - 2} figures) in {out}")
    return 0
