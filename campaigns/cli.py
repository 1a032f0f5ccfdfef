"""``quadcosim sweep``: a robustness campaign of many co-simulations on Dask.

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
    import math

    from quadcosim.errors import UserError

    from .execute import CONNECT_TIMEOUT_S, prepare, run_campaign
    from .spec import parse_distribution_option

    for name, value in (("--samples", args.samples), ("--workers", args.workers)):
        if value is not None and value <= 0:
            raise UserError(f"{name}: expected an integer > 0, got {value}")
    if args.allowed_failures is not None and args.allowed_failures < 0:
        raise UserError(f"--allowed-failures: expected an integer >= 0, got "
                        f"{args.allowed_failures}")
    if args.retry_failed and not args.resume:
        raise UserError("--retry-failed: only with --resume")
    if args.resume and args.force:
        raise UserError("--resume and --force exclude each other")
    if args.campaign is None and args.scenario is None:
        raise UserError("give a campaign file or --scenario with --param and --samples")
    timeout = CONNECT_TIMEOUT_S if args.connect_timeout is None else args.connect_timeout
    if not (math.isfinite(timeout) and 0 < timeout <= 3600):
        raise UserError(f"--connect-timeout: expected a number of seconds in (0, 3600], got "
                        f"{args.connect_timeout}")
    tls = {"ca_file": args.tls_ca_file, "cert": args.tls_cert, "key": args.tls_key}
    if any(tls.values()) and not (args.scheduler or "").startswith("tls://"):
        raise UserError("--tls-ca-file/--tls-cert/--tls-key: only with a tls:// --scheduler")
    if args.scheduler is not None and args.workers is not None:
        raise UserError("--workers sizes the embedded cluster; an existing --scheduler has "
                        "its own workers")
    from .spec import load_campaign

    params = dict(parse_distribution_option(text) for text in args.params)
    from quadcosim.paper.catalogue import find
    from quadcosim.places import results_root

    path = find(args.campaign, kind="campaign") if args.campaign is not None else None
    campaign = load_campaign(path, scenario=args.scenario, parameters=params,
                             samples=args.samples, sampling=args.sampling, seed=args.seed,
                             metrics=args.metrics or None, overrides=args.overrides,
                             fmus=args.fmus)
    out = args.out or campaign.out or results_root() / "campaigns" / campaign.name
    from quadcosim.fileio import check_output_folder

    check_output_folder(out)  # before anything is computed
    plan = prepare(campaign)
    import logging

    import distributed  # noqa: F401 - its logging configuration, adjusted here

    # distributed logs to stderr itself (a lost scheduler: its reconnection errors, with
    # tracebacks); while samples run its records go to the campaign's log file instead
    # (execute.logging_to), and a failure is reported by quadcosim's own line
    for handler in logging.getLogger("distributed").handlers:
        handler.setLevel(logging.CRITICAL + 1)
    result = run_campaign(plan, out, scheduler=args.scheduler, connect_timeout=timeout,
                          tls=tls, n_workers=args.workers,
                          allowed_failures=args.allowed_failures, resume=args.resume,
                          force=args.force, retry_failed=args.retry_failed,
                          progress=not args.no_progress and sys.stderr.isatty(),
                          plots=not args.no_plots)
    print(format_summary(result.summary))
    print(f"results in {out}/: {', '.join(result.files)}")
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
        lines.append(f"ran {run['samples']} samples{fmus} on {run['workers']} workers in "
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
