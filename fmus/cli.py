"""``quadcosim build``: build the three FMUs (skipped when their sources have not changed)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .build import DEFAULT_OUT, build_all


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help=f"destination folder (default: {DEFAULT_OUT})")
    parser.add_argument("--force", action="store_true",
                        help="rebuild even if the FMUs are up to date")


def main(args: argparse.Namespace) -> int:
    from quadcosim.fileio import check_output_folder

    check_output_folder(args.out)
    build_all(args.out, force=args.force, log=print)
    return 0
