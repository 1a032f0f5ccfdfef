"""Benchmark of the co-simulation: the paper's scenario through the three FMUs vs in-process.

Runs ``scenarios/paper.toml`` (40 s at 1 ms, Gauss–Seidel mpc -> hinf -> plant, results.csv
written to a temporary folder, no plots) and ``quadcosim.models.closed_loop.simulate`` in this
one process, best of ``--repeat`` each, and prints wall time, real-time factor, time in each
FMU, the master's own share, the ratio co-simulation / in-process and the largest difference
between the two runs. Not a timed test: run it with ``python bench/bench_cosim.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.paper.project import load
from quadcosim.paper.run import run

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each (best is kept)")
    args = parser.parse_args()
    scenario = load(SCENARIO)  # builds the FMUs if needed, outside the timing
    cosim = inprocess = None
    best_cosim = best_inprocess = float("inf")
    with tempfile.TemporaryDirectory() as out:
        for _ in range(args.repeat):
            result = run(scenario, out=Path(out), plots=False, collect=True)
            if result.summary["run"]["loop_time_s"] < best_cosim:
                best_cosim, cosim = result.summary["run"]["loop_time_s"], result
            start = time.perf_counter()
            reference = simulate(ClosedLoopConfig())
            elapsed = time.perf_counter() - start
            if elapsed < best_inprocess:
                best_inprocess, inprocess = elapsed, reference
    stats = cosim.summary["run"]
    error = max(float(np.max(np.abs(cosim[name] - values)))
                for name, values in inprocess.columns.items())
    per_fmu = ", ".join(f"{name} {t:.2f} s" for name, t in stats["fmu_time_s"].items())
    print(f"co-simulation, 40 s at 1 ms   {best_cosim:6.2f} s loop (real-time factor "
          f"{stats['real_time_factor']:.1f}), wall incl. setup and metrics "
          f"{stats['wall_time_s']:.2f} s")
    print(f"  in the FMUs                 {stats['fmu_time_total_s']:6.2f} s ({per_fmu})")
    print(f"  master's own share          {stats['master_time_s']:6.2f} s "
          f"({100 * stats['master_overhead_fraction']:.1f} % of the loop; writing the table "
          f"{stats['writer_time_s']:.2f} s)")
    print(f"in-process closed loop        {best_inprocess:6.2f} s")
    print(f"ratio co-simulation / in-process  {best_cosim / best_inprocess:.2f}")
    print(f"largest difference co-simulation vs in-process  {error:.3g}")


if __name__ == "__main__":
    main()
