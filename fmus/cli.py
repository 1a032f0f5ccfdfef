"""``quadcosim build``: build the FMUs of both flavours (skipped when their sources have not
changed): the pythonfmu FMUs into ``DIR/``, the native FMI 2.0 and FMI 3.0 FMUs into
``DIR/native/fmi2/`` and ``DIR/native/fmi3/``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..places import fmus_folder

FLAVOURS = ("all", "pythonfmu", "native")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    default = fmus_folder()
    parser.add_argument("--out", type=Path, default=default, metavar="DIR",
                        help=f"destination folder (default: {default}): the pythonfmu FMUs "
                             "go there, the native FMUs into DIR/native/fmi2/ and "
                             "DIR/native/fmi3/")
    parser.add_argument("--flavour", choices=FLAVOURS, default="all",
                        help="which FMUs to build: the pythonfmu FMUs (they run the Python "
                             "models), the native FMUs (C, no Python), or all (default)")
    parser.add_argument("--force", action="store_true",
                        help="rebuild even if the FMUs are up to date")


def main(args: argparse.Namespace) -> int:
    from quadcosim.fileio import check_output_folder

    check_output_folder(args.out)
    if args.flavour in ("all", "pythonfmu"):
        from .build import build_all

        build_all(args.out, force=args.force, log=print)
    if args.flavour in ("all", "native"):
        from .native.build import build_native

        build_native(args.out / "native", force=args.force, log=print)
    return 0
