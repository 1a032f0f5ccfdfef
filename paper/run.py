"""A co-simulation run with the paper's observers: tracking metrics and figures.

:func:`run` is :func:`quadcosim.orchestrator.run` plus, when the scenario's instances play
the paper's roles (``[metrics]``, docs/scenarios.md), the streaming
:class:`~.metrics.TrackingMetrics` (``summary.json`` → ``metrics``) and the figures of
:mod:`.figures`. A scenario of other FMUs runs the same, with ``metrics_skipped`` saying why
there are none.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from quadcosim.orchestrator import execution
from quadcosim.orchestrator.observers import Observer
from quadcosim.orchestrator.structure import Scenario

from .figures import RunFigures
from .metrics import SkippedMetrics, reference_trajectory, roles, tracking_observer


def paper_observers(scenario: Scenario, out_dir: Path | None, plots: bool) -> list[Observer]:
    """The paper's observers of a run.

    Parameters
    ----------
    scenario : Scenario
    out_dir : Path or None
        The run's folder (None: no figures).
    plots : bool
        Draw the figures.

    Returns
    -------
    list of Observer
        The tracking metrics (or the reason there are none) and, with ``plots`` and a folder,
        the figures.
    """
    metrics, reason = tracking_observer(scenario)
    observers: list[Observer] = [metrics if metrics is not None else SkippedMetrics(reason)]
    if plots and out_dir is not None:
        r = roles(scenario)
        trajectory = metrics.trajectory if metrics is not None else \
            reference_trajectory(scenario, r.mpc)
        observers.append(RunFigures(out_dir, trajectory, r.plant, r.mpc, r.hinf))
    return observers


def run(scenario: Scenario, out: str | Path | None = None, *, progress: bool = False,
        plots: bool | None = None, write: bool = True, collect: bool = False,
        observers: Sequence[Observer] = (), **options) -> execution.RunResult:
    """Co-simulate ``scenario`` with the paper's metrics and figures.

    Parameters
    ----------
    scenario : Scenario
        From :func:`quadcosim.paper.project.load` (or the orchestrator's loaders).
    out : str or Path, optional
        Output folder; default the scenario's ``out``, else ``results/<name>/``.
    progress : bool
        Progress bar on stderr.
    plots : bool, optional
        Draw the figures; default the scenario's ``record.plots``.
    write, collect, observers, **options
        As for :func:`quadcosim.orchestrator.run`.
    """
    out_dir = scenario.output_folder(out)
    want_plots = scenario.recording.plots if plots is None else plots
    extra = paper_observers(scenario, out_dir if write else None, want_plots)
    return execution.run(scenario, out_dir, observers=[*extra, *observers], progress=progress,
                         write=write, collect=collect, **options)


__all__ = ["paper_observers", "run"]
