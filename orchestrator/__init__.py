"""The co-simulation master of FMI 2.0 and FMI 3.0 co-simulation FMUs (mixed in one scenario),
in libcosim's separation; it knows no particular FMU.

- :mod:`.structure` — the system structure: a resolved scenario as frozen, typed data;
- :mod:`.parse` — a scenario file (TOML) → plain data with source locations;
- :mod:`.resolve` — data + an FMU resolver → a validated :class:`Scenario`;
- :mod:`.fmu` — model descriptions (FMI 2.0 and 3.0) and FMU resolvers; :mod:`.slave` —
  running instances (one Slave, with its FMI 2.0 and its FMI 3.0 calls);
- :mod:`.algorithm` — *how*: fixed-step multi-rate Gauss–Seidel or Jacobi;
- :mod:`.manipulators` — what is changed during the run (events, fault injection);
- :mod:`.observers` — what is watched (results table, progress, non-finite guard, ...);
- :mod:`.execution` — ``step()`` = manipulators → algorithm → observers; :func:`run`;
- :mod:`.tables` — the results table files.

Format of scenario files, and what of FMI 3.0 the master uses: ``docs/scenarios.md``;
architecture: ``docs/architecture.md``.
"""

from quadcosim.errors import SimulationError

from .execution import Execution, RunResult, run
from .fmu import FmuResolver, PathResolver
from .manipulators import Manipulator
from .observers import Observer
from .parse import ScenarioDocument, parse_toml
from .resolve import load_scenario, resolve_scenario
from .structure import Scenario

__all__ = ["Execution", "FmuResolver", "Manipulator", "Observer", "PathResolver", "RunResult",
           "Scenario", "ScenarioDocument", "SimulationError", "load_scenario", "parse_toml",
           "resolve_scenario", "run"]
