"""``quadcosim init DIR``: copy the packaged scenarios and campaigns into DIR/scenarios/ for
editing.

The folder tree is kept, so the relative paths inside the files (``extends``, way-point
files, a campaign's scenario) work in the copy, and DIR becomes a project folder: commands
run there write their results into DIR/results/ (docs/scenarios.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=Path, metavar="DIR", help="the folder to write (created)")
    parser.add_argument("--force", action="store_true",
                        help="overwrite files that exist already")


def main(args: argparse.Namespace) -> int:
    from .catalogue import copy_out

    written = copy_out(args.folder, force=args.force)
    print(f"wrote {len(written)} files into {args.folder / 'scenarios'}/; "
          f"try: cd {args.folder} && quadcosim run scenarios/paper.toml")
    return 0
