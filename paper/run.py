"""A co-simulation run with the paper's observers: tracking metrics, figures, the page.

:func:`run` is :func:`quadcosim.orchestrator.run` plus, when the scenario's instances play
the paper's roles (``[metrics]``, docs/scenarios.md), the streaming
:class:`~.metrics.TrackingMetrics` (``summary.json`` → ``metrics``), the PNG figures of
:mod:`.figures` and the interactive ``results.html`` of :mod:`.interactive`. A scenario of
other FMUs runs the same, with ``metrics_skipped`` saying why there are none. Every run's
summary says which FMUs ran (:class:`FmuFlavours`): ``fmus`` (the flavour of the project's
FMUs) and each instance's ``flavour`` and ``fmi_version``.

The page is on by default, as the PNG figures are: it is what a person opens first, and
its cost is bounded — about 6 MB and 0.2 s for any run length, because it is drawn from the
figures' decimated rows (at most 20,000 per curve) and 4.8 MB of it is plotly.js — beside a
results table of 27 MB for the paper's 40 s run. ``plots=False`` (``--no-plots``, which
the tests and campaigns use) turns off both unless ``html=True`` asks for the page;
``record.html`` in the scenario and ``--no-html`` / ``--html`` choose the page alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from quadcosim.orchestrator import execution
from quadcosim.orchestrator.observers import Observer
from quadcosim.orchestrator.structure import Scenario

from .figures import RunFigures
from .interactive import RunPage
from .metrics import SkippedMetrics, reference_trajectory, roles, tracking_observer
from .project import fmu_flavours, scenario_flavour


class FmuFlavours(Observer):
    """Records in the summary which FMUs ran: their flavour and FMI version.

    Parameters
    ----------
    scenario : Scenario
        The resolved scenario; its FMU files are read now (:func:`~.project.fmu_flavours`).

    Notes
    -----
    ``summary.json`` gains ``fmus`` (:func:`~.project.scenario_flavour`: ``"pythonfmu"``,
    ``"native"``, ``"native-fmi3"``, ``"mixed"``, or null without a project FMU) and, in each
    entry of ``instances``, ``flavour`` (the same names, null for another FMU) and
    ``fmi_version`` (``"2.0"``, ``"3.0"``).
    """

    def __init__(self, scenario: Scenario):
        self.flavours = fmu_flavours(scenario)

    def contribute(self, summary: dict) -> None:
        """Add ``fmus`` and each instance's ``flavour`` and ``fmi_version`` to ``summary``."""
        summary["fmus"] = scenario_flavour(self.flavours)
        for name, entry in self.flavours.items():
            summary.get("instances", {}).get(name, {}).update(entry)


def paper_observers(scenario: Scenario, out_dir: Path | None, plots: bool,
                    html: bool = False) -> list[Observer]:
    """The paper's observers of a run.

    Parameters
    ----------
    scenario : Scenario
    out_dir : Path or None
        The run's folder (None: no figures, no page).
    plots : bool
        Draw the PNG figures.
    html : bool
        Write the interactive page ``results.html``.

    Returns
    -------
    list of Observer
        The FMUs' flavours (:class:`FmuFlavours`), the tracking metrics (or the reason there
        are none) and, with a folder, the figures (``plots``) and the page (``html``), after
        the metrics so that the page shows them.
    """
    metrics, reason = tracking_observer(scenario)
    observers: list[Observer] = [FmuFlavours(scenario),
                                 metrics if metrics is not None else SkippedMetrics(reason)]
    if (plots or html) and out_dir is not None:
        r = roles(scenario)
        trajectory = metrics.trajectory if metrics is not None else \
            reference_trajectory(scenario, r.mpc)
        if plots:
            observers.append(RunFigures(out_dir, trajectory, r.plant, r.mpc, r.hinf))
        if html:
            observers.append(RunPage(out_dir, trajectory, r.plant, r.mpc, r.hinf))
    return observers


def wants_html(scenario: Scenario, plots: bool | None = None, html: bool | None = None) -> bool:
    """Whether a run writes ``results.html``.

    Parameters
    ----------
    scenario : Scenario
        Its ``record.html`` and ``record.plots``.
    plots, html : bool, optional
        The caller's choices (``--no-plots``, ``--html`` / ``--no-html``).

    Returns
    -------
    bool
        ``html`` when given; else False when ``plots`` is False; else the scenario's
        ``record.html`` when it has one; else its ``record.plots``.
    """
    if html is not None:
        return html
    if plots is False:
        return False
    recording = scenario.recording
    return recording.plots if recording.html is None else recording.html


def run(scenario: Scenario, out: str | Path | None = None, *, progress: bool = False,
        plots: bool | None = None, html: bool | None = None, write: bool = True,
        collect: bool = False, observers: Sequence[Observer] = (),
        **options) -> execution.RunResult:
    """Co-simulate ``scenario`` with the paper's metrics, figures and page.

    Parameters
    ----------
    scenario : Scenario
        From :func:`quadcosim.paper.project.load` (or the orchestrator's loaders).
    out : str or Path, optional
        Output folder; default the scenario's ``out``, else ``results/<name>/``.
    progress : bool
        Progress bar on stderr.
    plots : bool, optional
        Draw the PNG figures; default the scenario's ``record.plots``. False also leaves out
        the page unless ``html`` is True.
    html : bool, optional
        Write ``results.html``; default :func:`wants_html` (the scenario's ``record.html``,
        else as ``plots``).
    write, collect, observers, **options
        As for :func:`quadcosim.orchestrator.run`.
    """
    out_dir = scenario.output_folder(out)
    want_plots = scenario.recording.plots if plots is None else plots
    extra = paper_observers(scenario, out_dir if write else None, want_plots,
                            wants_html(scenario, plots, html))
    return execution.run(scenario, out_dir, observers=[*extra, *observers], progress=progress,
                         write=write, collect=collect, **options)


__all__ = ["FmuFlavours", "paper_observers", "run", "wants_html"]
