"""One command in a child process, timed: what bench_speed and bench_memory measure by."""

from __future__ import annotations

import os
import subprocess
import tempfile
import time


def user_environment() -> dict[str, str]:
    """This environment as a user's shell has it: Python caches bytecode (a CI or sandbox
    setting ``PYTHONDONTWRITEBYTECODE`` makes every process compile the project's modules
    again, ≈ 0.13 s a ``quadcosim run``)."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def run_child(command: list[str]) -> tuple[float, os.struct_rusage]:
    """Run ``command`` to its end in :func:`user_environment`; its wall time (s) and resource
    usage (``os.wait4``: CPU time, peak resident memory). Its stderr goes to a file (a pipe
    read only at the end could fill and stall it); a failure ends the benchmark with that
    stderr."""
    with tempfile.TemporaryFile() as stderr:
        start = time.perf_counter()
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr,
                                 env=user_environment())
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
        child.returncode = os.waitstatus_to_exitcode(status)
        if status != 0:
            stderr.seek(0)
            raise SystemExit(f"{' '.join(command)} failed: "
                             f"{stderr.read().decode(errors='replace')}")
    return wall, usage
