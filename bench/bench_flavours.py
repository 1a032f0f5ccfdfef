"""The FMUs' flavours side by side: pythonfmu, native FMI 2.0, native FMI 3.0 (docs/performance.md).

    python bench/bench_flavours.py [--repeat 5] [--samples 8]      (also: make bench)

For each flavour, measured in this one run, as medians of ``--repeat``:

* the co-simulation loop of ``scenarios/paper.toml`` (40 s, three FMUs) in our master, three
  ways: the master alone (``orchestrator.run`` without files: every step's row recorded into
  the master's blocks, the NaN check); the rows kept in memory with the tracking metrics
  (``paper.run.run(write=False, collect=True)``, what ``quadcosim.simulate`` does); and as
  ``quadcosim run`` records it (results.csv and the tracking metrics). Loop time, its
  real-time factor, µs per 1 ms macro step, the time inside the FMUs (their FMI calls);
* those loops against the compiled in-process loop of the same models
  (``models.closed_loop.simulate``, no FMI, its arrays in memory): the cost of co-simulation;
* the whole command ``quadcosim run --no-plots --no-html --fmus FLAVOUR`` as a subprocess
  (start-up, FMU loading, loop, files), and its ratio to the pythonfmu flavour's;
* campaign throughput: ``--samples`` samples of the paper's campaign shortened to 10 s, on one
  local Dask worker (samples per minute per worker, the cluster's start-up not counted).

The FMUs are built before anything is timed. Not a timed test: nothing is asserted about
speed; the machine's load average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

from bench_campaign import bench_campaign
from child import run_child

from quadcosim.campaigns.execute import prepare, run_campaign
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.orchestrator import run as run_scenario
from quadcosim.paper.project import FLAVOURS, build_fmus, load
from quadcosim.paper.run import run

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper.toml"
SIMULATED, STEPS = 40.0, 40_000


LOOPS = ("master", "memory", "files")


def loop(flavour: str, repeat: int) -> dict:
    """The co-simulation loops of the paper's scenario with ``flavour``'s FMUs: way (LOOPS) →
    median loop time (s) and median time in the FMUs (s)."""
    scenario = load(SCENARIO, fmus=flavour)
    runs: dict[str, list] = {way: [] for way in LOOPS}
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeat):
            runs["master"].append(run_scenario(scenario, write=False).summary["run"])
            runs["memory"].append(run(scenario, write=False, collect=True, plots=False,
                                      html=False).summary["run"])
            runs["files"].append(run(scenario, out=Path(out), plots=False,
                                     html=False).summary["run"])
    return {way: (median(r["loop_time_s"] for r in runs[way]),
                  median(r["fmu_time_total_s"] for r in runs[way])) for way in LOOPS}


def command(flavour: str, repeat: int) -> float:
    """Median wall time (s) of the whole ``quadcosim run`` process, after one untimed run (the
    bytecode caches written, as on a user's machine)."""
    walls = []
    with tempfile.TemporaryDirectory() as out:
        argv = [sys.executable, "-m", "quadcosim", "run", str(SCENARIO), "--no-plots",
                "--no-html", "--no-progress", "--fmus", flavour, "--out", out]
        run_child(argv)
        for _ in range(repeat):
            walls.append(run_child(argv)[0])
    return median(walls)


def campaign(flavour: str, samples: int) -> float:
    """Samples per minute on one worker (from the first task to the last result)."""
    plan = prepare(bench_campaign(samples, 10.0, fmus=flavour))
    with tempfile.TemporaryDirectory() as tmp:
        result = run_campaign(plan, Path(tmp) / flavour, n_workers=1, progress=False,
                              plots=False, report=False)
    assert result.failed == 0, [r["reason"] for r in result.rows]
    return 60 * len(result.ran) / result.wall_time_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each (median kept)")
    parser.add_argument("--samples", type=int, default=8, help="campaign samples per flavour")
    args = parser.parse_args()
    for flavour in FLAVOURS:  # built (or found up to date) before any timing
        build_fmus(flavour=flavour)
    before = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average {before[0]:.2f} {before[1]:.2f} "
          f"{before[2]:.2f} (1, 5, 15 min) before; medians of {args.repeat}")
    walls = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        simulate(ClosedLoopConfig(), compiled=True)
        walls.append(time.perf_counter() - start)
    in_process = median(walls)
    loops = {f: loop(f, args.repeat) for f in FLAVOURS}
    commands = {f: command(f, args.repeat) for f in FLAVOURS}
    rates = {f: campaign(f, args.samples) for f in FLAVOURS}

    print(f"\nin-process compiled loop (no FMI): {in_process:.3f} s, real-time factor "
          f"{SIMULATED / in_process:.0f}")
    names = {"master": "master alone", "memory": "rows in memory + metrics",
             "files": "results.csv + metrics"}
    print("\nflavour       loop                       loop s   real-time factor   µs/step   "
          "in FMUs µs/step   loop / in-process")
    for f in FLAVOURS:
        for way in LOOPS:
            lp, fm = loops[f][way]
            print(f"{f:12s}  {names[way]:24s} {lp:7.3f}   {SIMULATED / lp:16.0f}   "
                  f"{lp / STEPS * 1e6:7.2f}   {fm / STEPS * 1e6:15.2f}   {lp / in_process:17.2f}")
    print("\nflavour       quadcosim run s   run / pythonfmu run   samples/min/worker")
    for f in FLAVOURS:
        print(f"{f:12s}  {commands[f]:15.2f}   {commands[f] / commands['pythonfmu']:19.2f}   "
              f"{rates[f]:18.1f}")
    after = os.getloadavg()
    print(f"\nload average after: {after[0]:.2f} {after[1]:.2f} {after[2]:.2f}")


if __name__ == "__main__":
    main()
