"""The quadrotor application of the generic master: the paper's FMUs, metrics and figures.

The orchestrator (:mod:`quadcosim.orchestrator`) co-simulates any FMUs and knows nothing of
quadrotors. This package adds what is particular to the paper's system:

- :mod:`.project` — the project's own FMUs by name (built on the way: the FMU resolver of
  ``quadcosim run``), the default scenario, and :func:`~.project.load` (TOML or SSP);
- :mod:`.metrics` — the tracking metrics, computed while the run goes (exact);
- :mod:`.figures` — the paper's Figs. 2–4 and the inputs/disturbances of a run;
- :mod:`.run` — :func:`~.run.run`: a run with the paper's observers; ``quadcosim run``;
- :mod:`.inprocess` — the same models stepped in-process, the reference of the co-simulation.
"""
