"""``quadcosim inprocess``: the paper's scenario in-process (no FMI), nominal and ±20 % inertia.

This is the reference the co-simulation is checked against; it prints the tracking table
and can write the metrics as JSON.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, metavar="FILE",
                        help="also write the metrics of every case to FILE")


def main(args: argparse.Namespace) -> int:
    from quadcosim.fileio import check_output_file

    if args.json:
        check_output_file(args.json, "--json")
    from tqdm import tqdm

    from quadcosim.models.closed_loop import paper_variants, simulate
    from quadcosim.models.metrics import tracking_metrics, tracking_table

    metrics, wall = {}, {}
    variants = paper_variants()
    for label, config in tqdm(variants.items(), total=len(variants), desc="in-process runs",
                              unit="run", delay=1.0, file=sys.stderr):
        start = time.perf_counter()
        result = simulate(config)
        wall[label] = time.perf_counter() - start
        metrics[label] = tracking_metrics(result.time, result.columns, config.trajectory,
                                          config.disturbances)
    print(tracking_table(metrics))
    print("\nwall time per 40 s run: " + ", ".join(f"{k} {v:.2f} s" for k, v in wall.items()))
    if args.json:
        from quadcosim.fileio import write_json_atomic
        write_json_atomic(args.json, {"metrics": metrics, "wall_time_s": wall})
    return 0
