"""``quadcosim scenarios``: the packaged scenarios and campaigns, with their descriptions.

Each name runs as ``quadcosim run NAME`` (a campaign: ``quadcosim sweep NAME``);
``quadcosim init DIR`` copies them out for editing.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--paths", action="store_true", help="also print each file's path")
    parser.add_argument("--names", choices=("scenario", "campaign"),
                        help="print only the names of that kind, one a line, each as "
                             "'quadcosim run NAME' (or 'sweep NAME') takes it: the full "
                             "name, and its last part alone where no other file shares it "
                             "(for scripts and shell completion)")


def names(kind: str) -> list[str]:
    """The names of the packaged files of ``kind`` that :func:`~.catalogue.find` takes.

    Parameters
    ----------
    kind : str
        ``"scenario"`` or ``"campaign"``.

    Returns
    -------
    list of str
        Each file's name (``tracking/circle-paper``), then the last parts that name one
        file alone (``circle-paper``), without repeats.
    """
    from collections import Counter

    from .catalogue import packaged_files

    full = [f.name for f in packaged_files() if f.kind == kind]
    last = Counter(n.rpartition("/")[2] for n in full)
    short = [n.rpartition("/")[2] for n in full if last[n.rpartition("/")[2]] == 1]
    return list(dict.fromkeys(full + short))


def main(args: argparse.Namespace) -> int:
    from .catalogue import packaged_files

    if args.names:
        print("\n".join(names(args.names)))
        return 0
    found = packaged_files()
    width = max(len(f.name) for f in found)
    for kind in ("scenario", "campaign"):
        print(f"{kind}s:")
        for f in (f for f in found if f.kind == kind):
            print(f"  {f.name:<{width}}  {f.description}"
                  + (f"\n  {'':<{width}}  {f.path}" if args.paths else ""))
    return 0
