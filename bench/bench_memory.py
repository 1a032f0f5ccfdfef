"""Peak memory of ``quadcosim run`` against the simulated time: constant, not growing.

    python bench/bench_memory.py [--stop-times 40 400 3600] [--format csv parquet]

Runs the paper's scenario with ``--set stop_time=T`` (default recording: every 1 ms step,
every output) in a child process per case, and reports for each: the child's peak resident
memory (``wait4`` rusage, so exactly that process), its wall time, the time spent writing
the table, the table's size and the size per simulated hour, and how far each peak is from
the smallest. Not a timed test.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from child import run_child

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"


def measure(stop_time: float, fmt: str, out: Path) -> dict:
    """Peak RSS (MB), wall time (s) and table size (MB) of one run in a child process."""
    command = [sys.executable, "-m", "quadcosim", "run", str(SCENARIO), "--no-plots",
               "--no-progress", "--out", str(out), "--set", f"stop_time={stop_time!r}"]
    if fmt != "csv":
        command += ["--set", f'record={{format = "{fmt}"}}']
    wall, usage = run_child(command)
    table = out / f"results.{fmt}"
    run = json.loads((out / "summary.json").read_text())["run"]
    return {"stop_time_s": stop_time, "format": fmt, "peak_rss_mb": usage.ru_maxrss / 1024,
            "wall_s": wall, "table_mb": table.stat().st_size / 1e6,
            "write_s": run["writer_time_s"], "loop_s": run["loop_time_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-times", type=float, nargs="+", default=[40.0, 400.0, 3600.0])
    parser.add_argument("--format", dest="formats", nargs="+", default=["csv"],
                        choices=("csv", "parquet"))
    args = parser.parse_args()
    subprocess.run([sys.executable, "-m", "quadcosim", "build"], check=True,
                   stdout=subprocess.DEVNULL)
    rows = []
    with tempfile.TemporaryDirectory(prefix="quadcosim-bench-memory-") as tmp:
        for fmt in args.formats:
            for stop_time in args.stop_times:
                rows.append(measure(stop_time, fmt, Path(tmp) / f"{fmt}-{stop_time:g}"))
                r = rows[-1]
                print(f"{fmt:8s} {r['stop_time_s']:8g} s simulated: peak RSS "
                      f"{r['peak_rss_mb']:7.1f} MB, wall {r['wall_s']:7.1f} s (loop "
                      f"{r['loop_s']:.1f} s, writing the table {r['write_s']:.2f} s), table "
                      f"{r['table_mb']:8.1f} MB ({r['table_mb'] * 3600 / stop_time:8.1f} MB "
                      f"per simulated hour)", flush=True)
    for fmt in args.formats:
        peaks = [r["peak_rss_mb"] for r in rows if r["format"] == fmt]
        print(f"{fmt}: largest peak / smallest peak = {max(peaks) / min(peaks):.3f} "
              f"(constant memory: within 1.15)")


if __name__ == "__main__":
    main()
