"""quadcosim: FMI co-simulation of the Raffo–Ortega–Rubio (IFAC 2008) quadrotor control strategy.

The Python API (docs/api.md) is importable from here; it loads numpy, FMPy and the rest only
when first used, so ``import quadcosim`` and ``quadcosim --help`` stay light:

load_scenario
    A scenario file or a packaged scenario by name, resolved (:class:`Scenario`).
simulate
    Co-simulate it through the FMUs: a :class:`Result` (table, metrics, figures, DataFrame).
inprocess
    The same models stepped without FMI.
sweep
    A robustness campaign on Dask: the samples as a DataFrame.
linear_models
    The error models and the attitude loop as python-control systems.
report
    The linear stability report.
export_ssp
    The scenario as an SSP 1.0 archive for other FMI tools.
UserError, SimulationError
    What the functions raise for bad input and for a run that fails.

Sub-packages
------------
quadcosim.models
    The mathematics of the paper: plant, E-SSPC, nonlinear H-infinity, trajectories, metrics.
quadcosim.fmus
    The FMUs: thin adapters over the models, and their build.
quadcosim.orchestrator
    The FMPy-based co-simulation master.
quadcosim.analysis
    Linear stability analysis with python-control.
quadcosim.campaigns
    Robustness campaigns on Dask.
"""

__version__ = "0.1.0"

#: Public name → the module that defines it (imported on first use, PEP 562).
_API = {
    "load_scenario": "quadcosim.api", "simulate": "quadcosim.api",
    "inprocess": "quadcosim.api", "sweep": "quadcosim.api",
    "linear_models": "quadcosim.api", "report": "quadcosim.api",
    "export_ssp": "quadcosim.api",
    "Scenario": "quadcosim.api", "Result": "quadcosim.api", "LinearModels": "quadcosim.api",
    "UserError": "quadcosim.errors", "SimulationError": "quadcosim.errors",
    "QuadcosimError": "quadcosim.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'quadcosim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
