"""``quadcosim run``: co-simulate a scenario through its FMUs and leave readable results.

Writes ``results.csv`` (or ``.parquet``), ``summary.json``, the PNG plots and the interactive
``results.html`` into the output folder, prints the tracking table and the run statistics.
Bad input is a one-line error and exit code 2, a failed run exit code 3 (handled by
``quadcosim.cli``). The run is :func:`quadcosim.simulate` of :func:`quadcosim.load_scenario`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: The FMUs' flavours ``--fmus`` takes (quadcosim.paper.project.FLAVOURS, without importing
#: it: ``quadcosim --help`` stays light).
FLAVOURS = ("pythonfmu", "native", "native-fmi3")


def add_fmus_argument(parser: argparse.ArgumentParser, what: str = "the scenario's") -> None:
    """The ``--fmus`` option of ``run``, ``sweep`` and ``export-ssp``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    what : str
        Whose ``fmus`` field it overrides, for the help text.
    """
    parser.add_argument("--fmus", choices=FLAVOURS, default=None,
                        help=f"the project's FMUs to run: pythonfmu (they run the Python "
                             f"models), native (C, no Python, FMI 2.0) or native-fmi3 (the "
                             f"native FMUs as FMI 3.0); default: {what} 'fmus', else "
                             f"pythonfmu. Built when missing or stale")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", default=None,
                        help="scenario file (TOML), SSP archive (.ssp), or the name of a "
                             "packaged scenario ('quadcosim scenarios'); default "
                             "scenarios/paper.toml of the working folder, else the packaged "
                             "paper scenario")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: the scenario's 'out', else "
                             "results/<scenario name>/, in the user's data folder outside a "
                             "project folder)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="INST.VAR=VALUE",
                        help="override a parameter or an unconnected input's start value "
                             "(e.g. plant.Ixx=0.0048), or a top-level field (stop_time=10); "
                             "repeatable")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                        help="master algorithm (default: the scenario's, else gauss-seidel)")
    add_fmus_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-plots", action="store_true",
                        help="do not write the PNG plots (nor results.html, unless --html)")
    parser.add_argument("--html", action=argparse.BooleanOptionalAction, default=None,
                        help="write the interactive page results.html (default: the "
                             "scenario's record.html, else as the plots: on)")


def print_report(result) -> None:
    """The tracking table and the run statistics of a run, on stdout.

    Parameters
    ----------
    result : quadcosim.Result or RunResult
        A finished run (:func:`quadcosim.simulate`'s, or ``quadcosim.orchestrator.run``'s):
        its summary's metrics and timing statistics (s), its folder and the files written.
    """
    from quadcosim.models.metrics import tracking_table

    summary, stats = result.summary, result.summary["run"]
    versions = sorted({entry.get("fmi_version") for entry in summary["instances"].values()
                       if entry.get("flavour")} - {None})
    fmus = f", {summary['fmus']} FMUs (FMI {', '.join(versions)})" \
        if summary.get("fmus") and versions else ""
    print(f"scenario {summary['scenario']} ({summary['file']}), {summary['algorithm']}, "
          f"order {' -> '.join(summary['order'])}{fmus}")
    if summary.get("metrics"):
        print(tracking_table({summary["scenario"]: summary["metrics"]}))
    else:
        print(f"(no tracking metrics: {summary.get('metrics_skipped')})")
    per_fmu = ", ".join(f"{k} {v:.2f} s" for k, v in stats["fmu_time_s"].items())
    print(f"simulated {stats['simulated_time_s']:g} s in {stats['loop_time_s']:.2f} s "
          f"(real-time factor {stats['real_time_factor']:.1f}); in the FMUs: {per_fmu}; "
          f"master {stats['master_time_s']:.2f} s "
          f"({100 * stats['master_overhead_fraction']:.1f} %, of which writing the table "
          f"{stats['writer_time_s']:.2f} s); wall {stats['wall_time_s']:.2f} s")
    if result.out_dir is not None:
        print(f"results in {result.out_dir}/: {', '.join(result.files)}")


def main(args: argparse.Namespace) -> int:
    from quadcosim.api import load_scenario, simulate

    from .catalogue import DEFAULT_NAME

    scenario = load_scenario(DEFAULT_NAME if args.scenario is None else args.scenario,
                             args.overrides, algorithm=args.algorithm, fmus=args.fmus)
    result = simulate(scenario, out=True if args.out is None else args.out,
                      progress=not args.no_progress and sys.stderr.isatty(),
                      plots=False if args.no_plots else None, html=args.html,
                      table=False)  # streamed to results.csv: memory bounded for any length
    print_report(result)
    return 0
