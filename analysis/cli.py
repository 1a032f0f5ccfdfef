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


def report_options(scenario, variants=(), *, thrust: float | None = None, tilt: float = 0.0,
                   gamma: float | None = None, tilt_limit: float = math.radians(80.0),
                   progress: bool = True):
    """What :func:`~quadcosim.analysis.report.build_report` analyses, from resolved scenarios.

    Parameters
    ----------
    scenario : quadcosim.orchestrator.structure.Scenario
        The scenario analysed (the project's FMUs).
    variants : sequence of Scenario
        Scenarios whose plant inertia gives the attitude loop's robustness cases.
    thrust : float, optional
        Operating-point thrust of the E-SSPC error models (N), in (0, 1000 m g]; default
        the nominal hover m g.
    tilt : float
        Operating-point roll (rad), in (−π/2, π/2).
    gamma : float, optional
        Design attenuation level of the H∞ loop, > ω_u (default 1).
    tilt_limit : float
        Largest tilt of the envelope grid (rad), in (0, π/2).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    quadcosim.analysis.report.ReportOptions

    Raises
    ------
    UserError
        A value out of its range (named as the command's option).
    """
    from quadcosim.errors import UserError
    from quadcosim.paper.inprocess import closed_loop_config

    from .attitude import DEFAULT_GAMMA
    from .esspc_loops import OperatingPoint
    from .report import ReportOptions

    config = closed_loop_config(scenario)
    labels = {}
    for variant in variants:
        plant = closed_loop_config(variant).plant
        labels[variant_label(config.plant, plant)] = (plant.Ixx, plant.Iyy, plant.Izz)
    hover = config.esspc.m * config.esspc.g
    thrust = hover if thrust is None else thrust
    if not (math.isfinite(thrust) and 0 < thrust <= MAX_THRUST_OVER_HOVER * hover):
        raise UserError(f"--thrust must be a thrust in (0, {MAX_THRUST_OVER_HOVER * hover:g}] N "
                        f"(at most {MAX_THRUST_OVER_HOVER:g} m g), got {thrust:g}")
    if not (math.isfinite(tilt) and abs(tilt) < math.pi / 2):
        raise UserError(f"--tilt must be within (-90, 90) degrees, got {math.degrees(tilt):g} "
                        "(at ±90° the height loop loses its input)")
    gamma = DEFAULT_GAMMA if gamma is None else gamma
    if not (math.isfinite(gamma) and gamma > config.hinf.wu):
        raise UserError(f"--gamma must exceed w_u = {config.hinf.wu:g}, got {gamma:g}")
    if not (math.isfinite(tilt_limit) and 0.0 < tilt_limit < math.pi / 2):
        raise UserError(f"--tilt-limit must be within (0, 90) degrees, got "
                        f"{math.degrees(tilt_limit):g}")
    return ReportOptions(scenario=scenario.name, config=config, variants=labels,
                         point=OperatingPoint(U1=thrust, phi=tilt), gamma=gamma,
                         tilt_limit=tilt_limit, progress=progress)


def main(args: argparse.Namespace) -> int:
    from quadcosim.api import report
    from quadcosim.paper.inprocess import DEFAULT_SCENARIOS
    from quadcosim.places import results_root

    out = args.out if args.out is not None else results_root() / "report"
    main_scenario, *variants = args.scenarios or DEFAULT_SCENARIOS
    built = report(main_scenario, variants, format=args.format, out=out,
                   thrust=args.thrust, tilt=math.radians(args.tilt), gamma=args.gamma,
                   tilt_limit=math.radians(args.tilt_limit), progress=not args.no_progress)
    for verdict in built.data["verdicts"]:
        print(f"{verdict['verdict']:4s}  {verdict['loop']}: {verdict['value']}")
    name = "report.html" if args.format == "html" else "report.md"
    print(f"wrote {out / name} and {out / 'report.json'} ({len(built.figures)} figures) in {out}")
    return 0
