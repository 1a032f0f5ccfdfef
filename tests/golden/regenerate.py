"""Write the reference CSVs of this folder from the current FMUs (run by hand, on purpose).

    python tests/golden/regenerate.py

Only when a change is meant to change results: review the diff of the CSVs, and say why in
the commit message.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cases import FMU_CASES, HERE, fmu_result, paper_result, write_reference  # noqa: E402

from quadcosim.fmus.build import DEFAULT_OUT, build_all  # noqa: E402
from quadcosim.paper.project import load  # noqa: E402
from quadcosim.paper.run import run  # noqa: E402


def main() -> None:
    fmus = build_all(DEFAULT_OUT)
    for name in FMU_CASES:
        write_reference(HERE / f"{name}.csv", fmu_result(name, fmus[name]))
    with tempfile.TemporaryDirectory() as out:
        run(load(HERE.parents[1] / "scenarios" / "paper.toml"), out=out, plots=False)
        write_reference(HERE / "paper.csv", paper_result(Path(out) / "results.csv"))
    print(f"wrote the references in {HERE}")


if __name__ == "__main__":
    main()
