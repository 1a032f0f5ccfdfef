"""The FMPy co-simulation master, in libcosim's separation.

- :mod:`.scenario` — *what*: FMU instances, parameters, connections, steps, events, recording
  (TOML files, validated; ``docs/scenarios.md``).
- :mod:`.algorithm` — *how*: fixed-step multi-rate Gauss–Seidel or Jacobi.
- :mod:`.events` — manipulators: set, bias, ramp, reset (disturbances, sensor faults).
- :mod:`.observers` — results table, summary.json, progress bar, plots.
- :mod:`.execution` — :func:`run`, the Python API behind ``quadcosim run``.
"""

from .execution import RunResult, run
from .scenario import Scenario, load_scenario
from .slave import SimulationError

__all__ = ["RunResult", "Scenario", "SimulationError", "load_scenario", "run"]
