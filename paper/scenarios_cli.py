"""``quadcosim scenarios``: the packaged scenarios and campaigns, with their descriptions.

Each name runs as ``quadcosim run NAME`` (a campaign: ``quadcosim sweep NAME``);
``quadcosim init DIR`` copies them out for editing.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--paths", action="store_true", help="also print each file's path")


def main(args: argparse.Namespace) -> int:
    from .catalogue import packaged_files

    found = packaged_files()
    width = max(len(f.name) for f in found)
    for kind in ("scenario", "campaign"):
        print(f"{kind}s:")
        for f in (f for f in found if f.kind == kind):
            print(f"  {f.name:<{width}}  {f.description}"
                  + (f"\n  {'':<{width}}  {f.path}" if args.paths else ""))
    return 0
