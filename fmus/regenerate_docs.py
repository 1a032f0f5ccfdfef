"""Rewrite the generated blocks of docs/fmus.md and docs/hosts.md from the built FMUs.

    python -m quadcosim.fmus.regenerate_docs

(builds the FMUs first when they are missing or stale; quadcosim.fmus.docs renders).
"""

from __future__ import annotations

import sys

from .build import DEFAULT_OUT, build_all
from .docs import DOC, HOSTS_DOC, render


def main() -> int:
    """Build the FMUs if needed and rewrite both documents; returns the exit code."""
    fmus = build_all(DEFAULT_OUT)
    for doc in (DOC, HOSTS_DOC):
        doc.write_text(render(doc.read_text(), fmus))
        print(f"updated {doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
