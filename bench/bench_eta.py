"""How right the progress bar's ETA is on a long run (default: 3,600 s of the paper's flight).

    python bench/bench_eta.py [--stop-time 3600]

Runs the paper's scenario for ``--stop-time`` s (no table written) with the progress bar of
``quadcosim run`` drawing into a buffer, reads the bar's own estimate of the remaining wall
time at 5, 10, 25, 50 and 75 % of the run, and prints it beside the remaining time actually
taken. Not a timed test.
"""

from __future__ import annotations

import argparse
import io
import time
from pathlib import Path

from quadcosim.orchestrator.observers import ProgressBar
from quadcosim.paper.project import load
from quadcosim.paper.run import run

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"
CHECKPOINTS = (0.05, 0.10, 0.25, 0.50, 0.75)


class RecordingBar(ProgressBar):
    """The run's progress bar, drawing into a buffer; notes its ETA at the checkpoints."""

    def __init__(self):
        super().__init__(file=io.StringIO())  # the bar draws, but not on the terminal
        self.estimates: list[tuple[float, float, float]] = []  # (fraction, wall, ETA)

    def started(self, execution) -> None:
        super().started(execution)
        self._total = execution.scenario.stop_time - execution.scenario.start_time
        self._next = 0

    def step_complete(self, k, t, bus) -> None:
        super().step_complete(k, t, bus)
        if self._next < len(CHECKPOINTS) and t >= CHECKPOINTS[self._next] * self._total:
            info = self.bar.format_dict
            rate = info["rate"] or (info["n"] / info["elapsed"] if info["elapsed"] else None)
            eta = (info["total"] - info["n"]) / rate if rate else float("nan")
            self.estimates.append((CHECKPOINTS[self._next], time.perf_counter(), eta))
            self._next += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=3600.0)
    args = parser.parse_args()
    scenario = load(SCENARIO, [f"stop_time={args.stop_time!r}"])
    bar = RecordingBar()
    run(scenario, write=False, observers=[bar])
    end = time.perf_counter()
    print(f"{args.stop_time:g} s simulated:")
    for fraction, at, eta in bar.estimates:
        actual = end - at
        print(f"  at {100 * fraction:3.0f} %: ETA {eta:7.1f} s, actually {actual:7.1f} s "
              f"({100 * (eta - actual) / actual:+5.1f} %)")


if __name__ == "__main__":
    main()
