"""What one process's BLAS is, and the paper run in-process there (test_bits_everywhere.py).

``python blas_probe.py OUT.npy`` prints one JSON line — the OpenBLAS core type and thread
count this process picked (threadpoolctl), and the SHA-256 of a matrix product computed with
numpy's ``@`` (the canary: it changes with the kernel's rounding) — and saves the 40 s paper
loop stepped in-process (time and the plant's 12 states) to OUT.npy.
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np
from threadpoolctl import threadpool_info

from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.parameters import STATE_NAMES, paper_disturbances


def main(out: str) -> int:
    blas = [p for p in threadpool_info() if p["internal_api"] == "openblas"]
    rng = np.random.default_rng(2008)
    a, b = rng.normal(size=(64, 64)), rng.normal(size=(64, 64))
    canary = hashlib.sha256((a @ b).tobytes()).hexdigest()
    run = simulate(ClosedLoopConfig(stop_time=40.0, disturbances=paper_disturbances()))
    np.save(out, np.column_stack([run.time] + [run[f"plant.{s}"] for s in STATE_NAMES]))
    print(json.dumps({"cores": sorted({p["architecture"] for p in blas}),
                      "threads": sorted({p["num_threads"] for p in blas}), "canary": canary}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
