"""``quadcosim sweep``: a robustness campaign of many co-simulations on Dask.

The command parses its options and runs :func:`quadcosim.sweep` with them (the same checks,
the same files); it prints the summary of the campaign that function returns.

Examples::

    quadcosim sweep scenarios/campaigns/paper-inertia.toml
    quadcosim sweep --scenario scenarios/paper.toml --param 'plant.m=normal(std=0.02)' \\
        --samples 50 --seed 3
    quadcosim sweep scenarios/campaigns/paper-inertia.toml --scheduler tcp://10.0.0.5:8786
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quadcosim.paper.cli import add_fmus_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("campaign", nargs="?", default=None,
                        help="campaign file (TOML, docs/campaigns.md) or a packaged campaign's "
                             "name ('quadcosim scenarios'); options below override it")
    parser.add_argument("--scenario", type=Path, help="base scenario file")
    parser.add_argument("--param", dest="params", action="append", default=[],
                        metavar="NAME=KIND(k=v,...)",
                        help="uncertain parameter, e.g. 'plant.Ixx=uniform(relative=0.2)', "
                             "'plant.m=normal(std=0.02)', 'events[1].time=uniform(low=14,"
                             "high=16)'; repeatable")
    parser.add_argument("--samples", "-n", type=int, help="number of samples")
    parser.add_argument("--sampling", choices=("lhs", "monte-carlo"),
                        help="Latin hypercube (default) or Monte Carlo")
    parser.add_argument("--seed", type=int, help="seed of the sampling (default 0)")
    parser.add_argument("--metric", dest="metrics", action="append", default=[],
                        metavar="NAME", help="metric to collect (repeatable; default the "
                                             "headline metrics)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="INST.VAR=VALUE",
                        help="fixed override of the base scenario in every sample; repeatable")
    add_fmus_argument(parser, "the campaign file's 'fmus', else the base scenario's")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="output folder (default: the campaign's 'out', else "
                             "results/campaigns/<name>/, in the user's data folder outside a "
                             "project folder)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="use an existing Dask scheduler, tcp:// or tls:// (default: an "
                             "embedded LocalCluster on this machine); tcp:// is not "
                             "authenticated: see docs/reliability.md")
    parser.add_argument("--connect-timeout", type=float, default=None, metavar="S",
                        help="time allowed to reach --scheduler (default 5 s)")
    parser.add_argument("--tls-ca-file", metavar="PEM",
                        help="CA certificate of a tls:// scheduler (default: dask's "
                             "distributed.comm.tls settings)")
    parser.add_argument("--tls-cert", metavar="PEM", help="client certificate (tls://)")
    parser.add_argument("--tls-key", metavar="PEM", help="client private key (tls://)")
    parser.add_argument("--workers", type=int,
                        help="workers of the embedded cluster (default: the CPU count)")
    parser.add_argument("--allowed-failures", type=int, metavar="N",
                        help="worker deaths a sample may cause before it is reported failed "
                             "(default 0 on the embedded cluster, the scheduler's own setting "
                             "on an existing one)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished samples of --out and run the missing ones")
    parser.add_argument("--retry-failed", action="store_true",
                        help="with --resume, run the failed samples again too")
    parser.add_argument("--force", action="store_true",
                        help="discard an existing table in --out and start over")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")


def main(args: argparse.Namespace) -> int:
    from quadcosim import signals
    from quadcosim.errors import QuadcosimError

    try:
        return _main(args)
    except QuadcosimError:
        raise
    except Exception as exc:
        # a signal raised inside the initialisation of a compiled module (scipy's pybind11
        # ones, imported when the samples are drawn) surfaces as that import's ImportError,
        # the interruption as its cause: it is the interruption, not an internal error
        interruption = signals.interruption(exc)
        if interruption is None:
            raise
        raise interruption from None


def _main(args: argparse.Namespace) -> int:
    """The campaign of the command's options, run by :func:`quadcosim.sweep`."""
    import logging

    import distributed  # noqa: F401 - its logging configuration, adjusted here

    from quadcosim.api import sweep

    from .spec import parse_distribution_option

    parameters = dict(parse_distribution_option(text) for text in args.params)
    # distributed logs to stderr itself (a lost scheduler: its reconnection errors, with
    # tracebacks); while samples run its records go to the campaign's log file instead
    # (execute.logging_to), and a failure is reported by quadcosim's own line
    for handler in logging.getLogger("distributed").handlers:
        handler.setLevel(logging.CRITICAL + 1)
    tls = {"ca_file": args.tls_ca_file, "cert": args.tls_cert, "key": args.tls_key}
    samples = sweep(args.campaign, scenario=args.scenario, parameters=parameters,
                    samples=args.samples, sampling=args.sampling, seed=args.seed,
                    metrics=args.metrics, overrides=args.overrides, fmus=args.fmus,
                    workers=args.workers, scheduler=args.scheduler,
                    connect_timeout=args.connect_timeout, tls=tls,
                    allowed_failures=args.allowed_failures,
                    out=True if args.out is None else args.out, resume=args.resume,
                    retry_failed=args.retry_failed, force=args.force,
                    progress=not args.no_progress and sys.stderr.isatty(),
                    plots=not args.no_plots)
    print(format_summary(samples.attrs["summary"]))
    print(f"results in {samples.attrs['out_dir']}/: {', '.join(samples.attrs['files'])}")
    return 0


def format_summary(summary: dict) -> str:
    """A short text table of the campaign's metric percentiles and failures.

    Parameters
    ----------
    summary : dict
        What ``campaign.json`` holds (:func:`quadcosim.campaigns.report.summarise`).
    """
    lines = [f"campaign {summary['campaign']}: {summary['ok']} ok, {summary['failed']} failed "
             f"of {summary['samples']} ({summary['sampling']}, seed {summary['seed']})"]
    run = summary["run"]
    if run["samples"]:
        rate = run["samples_per_minute"]
        fmus = f" ({run['fmus']} FMUs)" if run.get("fmus") else ""
        workers = f"{run['workers']} worker{'' if run['workers'] == 1 else 's'}"
        lines.append(f"ran {run['samples']} samples{fmus} on {workers} in "
                     f"{run['wall_time_s']:.1f} s ({rate:.1f} samples/min)")
    lines.append(f"{'metric':44s} {'p5':>11s} {'p50':>11s} {'p95':>11s} {'max':>11s}")
    for name, stats in summary["metrics"].items():
        cells = [stats.get(k) for k in ("p5", "p50", "p95", "max")]
        reason = stats.get("unavailable_reason")
        if reason and not stats.get("n") and not stats.get("non_finite"):
            lines.append(f"{name:44s} unavailable: {reason}")
            continue
        lines.append(f"{name:44s} " + " ".join(f"{c:11.4g}" if c is not None else f"{'-':>11s}"
                                               for c in cells)
                     + (f"  ({stats['unavailable']} unavailable: {reason})" if reason else ""))
    for item in summary["failure_reasons"]:
        lines.append(f"failed x{item['count']}: {item['reason']}")
    return "\n".join(lines)
