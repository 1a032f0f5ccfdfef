"""Campaign throughput with 1 and 2 local Dask workers, and their ratio.

    python bench/bench_campaign.py [--samples 16] [--stop-time 10]

Each configuration runs the same campaign (the paper's scenario shortened to ``--stop-time``
with its three moment steps moved inside the run, plant inertia uniform ±20 %) on a fresh
embedded LocalCluster. Throughput is samples per minute from the first submitted task to the
last result, so the cluster's start-up is not counted (it is printed separately). On a
machine with N free cores the ideal ratio of 2 workers to 1 is 2.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from quadcosim.campaigns.execute import prepare, run_campaign
from quadcosim.campaigns.spec import load_campaign
from quadcosim.orchestrator.parse import toml_literal

ROOT = Path(__file__).resolve().parents[1]


def bench_campaign(samples: int, stop_time: float, fmus: str | None = None):
    """The benchmark's campaign (module docstring) with ``fmus``'s FMUs (default pythonfmu)."""
    quarter = stop_time / 4  # the three steps at 1/4, 2/4, 3/4 of the run
    events = [{"time": quarter * (i + 1), "variable": f"plant.dist_tau_{axis}", "action": "set",
               "value": value} for i, (axis, value) in enumerate(
                   (("psi", 0.5), ("phi", 1.0), ("theta", 1.0)))]
    return load_campaign(
        scenario=ROOT / "scenarios" / "paper.toml", samples=samples, seed=1, name="bench",
        overrides=[f"stop_time={stop_time!r}", f"events={toml_literal(events)}",
                   f"metrics={toml_literal({'window': [0.0, stop_time]})}"],  # the whole run
        parameters={f"plant.{p}": {"distribution": "uniform", "relative": 0.2}
                    for p in ("Ixx", "Iyy", "Izz")},
        metrics=["position.rmse_3d_m", "attitude.peak_error_deg"], fmus=fmus)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--stop-time", type=float, default=10.0, help="s")
    args = parser.parse_args()
    plan = prepare(bench_campaign(args.samples, args.stop_time))
    print("load average (1, 5, 15 min) before: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            start = time.perf_counter()
            result = run_campaign(plan, Path(tmp) / f"w{workers}", n_workers=workers,
                                  progress=False, plots=False, report=False)
            total = time.perf_counter() - start
            assert result.failed == 0, [r["reason"] for r in result.rows]
            rates[workers] = 60 * len(result.ran) / result.wall_time_s
            print(f"{workers} worker(s): {len(result.ran)} samples of {args.stop_time:g} s in "
                  f"{result.wall_time_s:.1f} s -> {rates[workers]:.1f} samples/min "
                  f"(cluster start-up and teardown {total - result.wall_time_s:.1f} s)")
    print(f"throughput ratio 2 workers / 1 worker: {rates[2] / rates[1]:.2f}")
    print("load average (1, 5, 15 min) after: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
