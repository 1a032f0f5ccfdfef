"""quadcosim as a Python library: load a scenario, change it, simulate it, analyse it.

The functions here are what the command line does, as calls that return objects instead of
files (the files are written too when ``out`` is given)::

    import quadcosim

    scenario = quadcosim.load_scenario("paper")               # a packaged name, or a path
    heavier = scenario.with_changes({"plant.Ixx": 0.005, "stop_time": 20.0})
    result = quadcosim.simulate(heavier)                       # through the FMUs
    quadcosim.simulate(heavier, fmus="native")                 # the native FMUs: same bits
    result["plant.x"], result.time, result.metrics["position"]["rmse_3d_m"]
    result.to_pandas()                                         # a DataFrame indexed by time
    result.plot()                                              # the paper's figures
    quadcosim.inprocess(scenario)                              # the same loop without FMI
    models = quadcosim.linear_models(scenario)                 # python-control systems
    quadcosim.report(scenario)                                 # the stability report
    quadcosim.sweep("paper-inertia", samples=8)                # a Dask campaign: a DataFrame
    quadcosim.export_ssp(scenario, "paper.ssp")                # for other FMI tools

Each command of the command line is a thin layer over one of these functions (``run`` →
:func:`simulate`, ``inprocess`` → :func:`inprocess`, ``report`` → :func:`report`, ``sweep``
→ :func:`sweep`, ``export-ssp`` → :func:`export_ssp`, every scenario through
:func:`load_scenario`): it parses its options, calls the function and prints what it returns,
so the two cannot disagree. ``out=True`` asks :func:`simulate` and :func:`sweep` for the
folder their command writes to by default (it depends on the scenario or campaign loaded).

Errors are the command line's exception classes: :class:`quadcosim.UserError` (bad input:
the command's exit code 2), :class:`quadcosim.SimulationError` (a run that fails: 3), never
``SystemExit``. Units are SI throughout, angles in rad.

This module is, like :mod:`quadcosim.cli`, a composition root: it may import every package
of the project (lazily, so that ``import quadcosim`` stays light).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UserError

#: The FMUs' flavours :func:`~quadcosim.simulate`, :func:`~quadcosim.load_scenario` and
#: :func:`~quadcosim.sweep` take (``fmus=``; quadcosim.paper.project.FLAVOURS, docs/fmus.md): the
#: pythonfmu FMUs, the native FMUs as FMI 2.0, the native FMUs as FMI 3.0.
FLAVOURS = ("pythonfmu", "native", "native-fmi3")


class Scenario:
    """A resolved scenario, with where it came from so that it can be changed.

    Made by :func:`load_scenario`; immutable (:meth:`with_changes` returns a new one). Every
    attribute of the resolved system structure is readable here: ``name``, ``stop_time``
    (s), ``base_step`` (s), ``instances`` (name → instance with its FMU and values),
    ``connections``, ``events``, ``algorithm``, ``recording`` (see
    :class:`quadcosim.orchestrator.structure.Scenario`).

    Parameters
    ----------
    source : Path
        The scenario file (TOML) or SSP archive.
    changes : tuple of str
        The changes applied to it, as ``name=TOML literal`` (the text of ``--set``).
    algorithm : str or None
        ``"gauss-seidel"`` or ``"jacobi"``, or None for the file's.
    structure : quadcosim.orchestrator.structure.Scenario
        The resolved system structure.
    fmus : str or None
        The FMUs' flavour asked for (one of :data:`FLAVOURS`), or None for the file's
        ``fmus`` field, else ``"pythonfmu"``; kept as ``fmus_choice`` (the property
        :attr:`fmus` is the flavour the instances resolved to).
    """

    def __init__(self, source: Path, changes: tuple[str, ...], algorithm: str | None,
                 structure, fmus: str | None = None):
        self.source, self.changes, self.algorithm_choice = source, changes, algorithm
        self.fmus_choice = fmus
        self.structure = structure

    @property
    def fmus(self) -> str | None:
        """The flavour of the project's FMUs its instances resolved to (``"pythonfmu"``,
        ``"native"``, ``"native-fmi3"``), None when it names none of them."""
        from .paper.project import fmu_flavours, scenario_flavour

        return scenario_flavour(fmu_flavours(self.structure))

    def __getattr__(self, name: str):
        if name == "structure":  # not set yet: no recursion through __getattr__
            raise AttributeError(name)
        return getattr(self.structure, name)

    def __repr__(self) -> str:
        changed = f", changes={list(self.changes)}" if self.changes else ""
        return (f"<quadcosim.Scenario {self.structure.name!r} from {self.source}{changed}: "
                f"{len(self.structure.instances)} instances, {self.structure.stop_time:g} s>")

    def value(self, name: str):
        """The value a run starts with of ``instance.variable`` (a parameter or a start value).

        Parameters
        ----------
        name : str
            ``"plant.Ixx"``, ``"mpc.sample_time"`` …

        Raises
        ------
        UserError
            No such instance or variable.
        """
        instance, _, variable = name.partition(".")
        if instance not in self.structure.instances or not variable:
            raise UserError(f"{name}: expected instance.variable with an instance of "
                            f"{', '.join(self.structure.instances)}")
        try:
            return self.structure.instances[instance].value(variable)
        except KeyError:
            raise UserError(f"{name}: {instance} has no variable {variable!r}") from None

    def with_changes(self, changes: Mapping[str, Any] | Sequence[str] | None = None,
                     **fields) -> Scenario:
        """A copy with parameters, start values or top-level fields changed.

        Parameters
        ----------
        changes : mapping or sequence of str, optional
            ``{"plant.Ixx": 0.005, "mpc.sample_time": 0.1, "stop_time": 20.0,
            "events": []}``: instance values by ``instance.variable``, top-level fields by
            name, each as ``quadcosim run --set`` takes them; or the texts of ``--set``
            themselves, ``["plant.Ixx=0.005", "stop_time=20"]`` (a TOML value after ``=``).
        **fields
            Top-level fields as keywords (``stop_time=20.0``).

        Returns
        -------
        Scenario
            Resolved again, so a bad value is reported here, naming it.

        Raises
        ------
        UserError
            An unknown name or a value out of range.
        """
        return _load(self.source, self.changes + _change_texts(changes) + _change_texts(fields),
                     self.algorithm_choice, self.fmus_choice)


def _change_texts(changes: Mapping[str, Any] | Sequence[str] | None) -> tuple[str, ...]:
    """Changes as the texts of ``--set`` (``name=TOML literal``), in their order."""
    from .orchestrator.parse import toml_literal

    if changes is None:
        return ()
    if not isinstance(changes, Mapping):
        if isinstance(changes, str) or not all(isinstance(c, str) for c in changes):
            raise UserError(f"changes: expected a mapping of name to value or a sequence of "
                            f"'name=value' texts, got {changes!r}")
        return tuple(changes)
    texts = []
    for name, value in changes.items():
        if isinstance(value, np.generic):
            value = value.item()
        try:
            texts.append(f"{name}={toml_literal(value)}")
        except (TypeError, ValueError) as exc:
            raise UserError(f"{name}: {exc}") from None
    return tuple(texts)


def _load(source: Path, changes: tuple[str, ...], algorithm: str | None,
          fmus: str | None = None) -> Scenario:
    from .paper.project import load

    # the source kept absolute, so that with_changes works after a change of folder
    return Scenario(Path(source).absolute(), changes, algorithm,
                    load(source, list(changes), algorithm, fmus=fmus), fmus)


def _check_fmus(fmus: str | None) -> str | None:
    from .paper.project import check_flavour

    return None if fmus is None else check_flavour(fmus, "fmus")


def load_scenario(name_or_path: str | Path,
                  changes: Mapping[str, Any] | Sequence[str] | None = None, *,
                  algorithm: str | None = None, fmus: str | None = None,
                  **fields) -> Scenario:
    """A scenario file, or a packaged scenario by name, resolved as ``quadcosim run`` does.

    Parameters
    ----------
    name_or_path : str or Path
        A TOML scenario, an SSP archive, or a name that ``quadcosim scenarios`` lists
        (``"paper"``, ``"enhanced"``, ``"tracking/circle-enhanced"``).
    changes : mapping or sequence of str, optional
        Parameters, start values or top-level fields to change, as for
        :meth:`Scenario.with_changes` (``{"plant.Ixx": 0.005}``, or the texts of
        ``quadcosim run --set``: ``["plant.Ixx=0.005"]``); applied before the scenario is
        resolved, as ``--set`` is.
    algorithm : str, optional
        ``"gauss-seidel"`` or ``"jacobi"`` (default: the file's).
    fmus : str, optional
        The FMUs' flavour, one of :data:`FLAVOURS` (default: the file's ``fmus`` field, else
        ``"pythonfmu"``); only that flavour is built. :func:`simulate` can run another.
    **fields
        Top-level fields to change (``stop_time=10.0``).

    Returns
    -------
    Scenario

    Raises
    ------
    UserError
        No such file or name, an unknown flavour, or an invalid scenario (the message names
        the file, line and field).
    """
    from .paper.catalogue import find

    return _load(find(name_or_path), _change_texts(changes) + _change_texts(fields), algorithm,
                 _check_fmus(fmus))


def _as_scenario(scenario: Scenario | str | Path) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


@dataclass
class Result:
    """The recorded table and the summary of one run.

    Attributes
    ----------
    name : str
        The scenario's name.
    time : ndarray
        Recorded instants (s).
    columns : dict of str to ndarray
        ``instance.variable`` → values (SI units, rad), in the order of ``results.csv``.
    summary : dict
        What ``summary.json`` holds (for :func:`inprocess`: the metrics and the run's wall
        time).
    out_dir : Path or None
        The folder the files were written to (None: nothing written).
    files : list of str
        The files written there.
    complete : bool
        False when the run stopped early.
    """

    name: str
    time: np.ndarray
    columns: dict[str, np.ndarray]
    summary: dict
    out_dir: Path | None = None
    files: list[str] = field(default_factory=list)
    complete: bool = True
    _trajectory: Any = None

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name``: ``result["plant.x"]`` (SI units, rad).

        Parameters
        ----------
        name : str
            ``"time"`` or ``"instance.variable"``, a key of ``columns``.

        Returns
        -------
        ndarray
            One value per recorded instant.

        Raises
        ------
        KeyError
            No such column (the message lists them).
        """
        if name == "time":
            return self.time
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"{name!r}: no such column; the columns are "
                           f"{', '.join(self.columns)}") from None

    def __repr__(self) -> str:
        span = f"{self.time[0]:g}–{self.time[-1]:g} s" if self.time.size else "no rows"
        return (f"<quadcosim.Result {self.name!r}: {self.time.size} rows ({span}), "
                f"{len(self.columns)} columns>")

    @property
    def metrics(self) -> dict:
        """The tracking metrics of the summary, {} when the scenario has none.

        ``position`` (RMSE and maxima over the metrics window, m), ``attitude`` (rad),
        ``disturbance_responses`` (one dict per disturbance step: ``axis``, ``peak_deg``,
        ``settling_time_2pct_s`` …) and ``effort``; a metric the run does not cover is None,
        with the reason under ``unavailable``.
        """
        return self.summary.get("metrics") or {}

    def to_pandas(self):
        """The table as a pandas DataFrame indexed by ``time`` (s)."""
        import pandas as pd

        frame = pd.DataFrame(self.columns, index=pd.Index(self.time, name="time"))
        return frame

    def plot(self) -> dict:
        """The paper's figures of this run as matplotlib Figures (shown inline in a notebook).

        They are made with ``matplotlib.pyplot`` in the backend the caller has, which is
        left as it is: a notebook's ``%matplotlib inline`` shows them, a script shows them
        with ``plt.show()`` or saves them with ``fig.savefig``.

        Returns
        -------
        dict of str to matplotlib.figure.Figure
            ``"fig2_path_3d"`` (the 3-D path and the reference), ``"fig3_positions"``,
            ``"fig4_attitudes"``, ``"fig5_inputs_disturbances"`` — those whose columns the
            run recorded.
        """
        from .paper.figures import paper_figures

        return paper_figures(self.time, self.columns, self._trajectory, pyplot=True)


def _reference(structure):
    from .paper.metrics import reference_trajectory, roles

    try:
        return reference_trajectory(structure, roles(structure).mpc)
    except (UserError, KeyError, ValueError):
        return None  # not the paper's instances: the figures draw the held references


def _output_folder(out, default) -> Path | None:
    """``out`` as a folder: None or False for none, True for ``default()`` (the command's)."""
    if out is None or out is False:
        return None
    if out is True:
        return Path(default())
    if isinstance(out, (str, Path)):
        return Path(out)
    raise UserError(f"out: expected a folder (str or Path), True or None, got {out!r}")


def simulate(scenario: Scenario | str | Path, fmus: str | None = None, *,
             algorithm: str | None = None, out: str | Path | bool | None = None,
             progress: bool = False, plots: bool | None = False,
             html: bool | None = None, table: bool = True) -> Result:
    """Co-simulate a scenario through its FMUs, as ``quadcosim run`` does.

    Parameters
    ----------
    scenario : Scenario, str or Path
        From :func:`load_scenario`, or what it takes.
    fmus : str, optional
        The FMUs' flavour, as ``quadcosim run --fmus``: ``"pythonfmu"`` (the FMUs that run
        the Python models), ``"native"`` (the native FMUs, C, FMI 2.0) or ``"native-fmi3"``
        (the native FMUs as FMI 3.0), built on the way when missing or stale; every flavour
        gives the same bits. Default: the scenario's (``load_scenario(fmus=…)``, else the
        file's ``fmus`` field, else ``"pythonfmu"``).
    algorithm : str, optional
        ``"gauss-seidel"`` or ``"jacobi"`` (default: the scenario's).
    out : str, Path or bool, optional
        Also write ``results.csv`` and ``summary.json`` (and, with ``plots`` and ``html``,
        the PNG figures and ``results.html``) into this folder, as ``quadcosim run --out``
        does; True: into the folder ``quadcosim run`` writes to by default (the scenario's
        ``out``, else ``results/<name>/``, in the user's data folder outside a project
        folder). By default nothing is written.
    progress : bool
        A progress bar on stderr.
    plots : bool or None
        Write the PNG figures into ``out``; None: as the scenario's ``record.plots`` (what
        ``quadcosim run`` does without ``--no-plots``).
    html : bool, optional
        Write the interactive page ``results.html`` into ``out``; default the scenario's
        ``record.html``, else as ``plots``.
    table : bool
        Keep the recorded table in the Result (the default). False, with ``out``, for a run
        whose table would not fit in memory: it streams to the folder's ``results.csv``
        only (as ``quadcosim run`` does), and the Result has the summary but no rows.

    Returns
    -------
    Result
        Every recorded row (with ``table``); the same values as the command's
        ``results.csv``.

    Raises
    ------
    UserError
        Bad input (an unknown flavour, a bad scenario, an output folder that cannot be one).
    SimulationError
        An FMU failed during the run, or a value became non-finite.
    """
    from .paper.run import run

    _check_fmus(fmus)
    scenario = _as_scenario(scenario)
    again = algorithm is not None and algorithm != scenario.algorithm_choice
    if again or (fmus is not None and fmus != scenario.fmus):
        scenario = _load(scenario.source, scenario.changes,
                         scenario.algorithm_choice if algorithm is None else algorithm,
                         scenario.fmus_choice if fmus is None else fmus)
    structure = scenario.structure
    folder = _output_folder(out, structure.output_folder)
    written = folder is not None
    if not table and not written:
        raise UserError("table: False only with out (the table then goes to the folder only)")
    done = run(structure, out=folder, progress=progress, plots=plots if written else False,
               html=html if written else False, write=written, collect=table)
    return Result(structure.name, done.time, dict(done.columns), done.summary, done.out_dir,
                  list(done.files), done.complete, _reference(structure))


def inprocess(scenario: Scenario | str | Path) -> Result:
    """The scenario's models stepped in-process, without FMI (``quadcosim inprocess``).

    The reference of the co-simulation: for the project's scenarios it equals
    :func:`simulate` bit for bit (Gauss–Seidel) in the plant's states.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario of the project's FMUs (plant, E-SSPC, H∞, optionally wind) with only
        'set' events on the plant's disturbance inputs and rotor efficiencies.

    Returns
    -------
    Result
        The in-process table (its own column set: the plant's states, inputs and
        disturbances, the controllers' outputs); ``summary`` holds ``metrics`` and
        ``wall_time_s``.

    Raises
    ------
    UserError
        A scenario the in-process loop cannot run.
    """
    from .paper.inprocess import run_inprocess

    structure = _as_scenario(scenario).structure
    done = run_inprocess(structure)
    return Result(structure.name, done.time, done.columns,
                  {"metrics": done.metrics, "wall_time_s": done.wall_time_s},
                  _trajectory=done.config.trajectory)


#: The keys of :func:`sweep`'s ``tls`` (PEM files of a ``tls://`` scheduler).
_TLS_KEYS = ("ca_file", "cert", "key")


def _positive_int(name: str, value, minimum: int = 1) -> None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                              or value < minimum):
        raise UserError(f"{name}: expected an integer {'> 0' if minimum == 1 else '>= 0'}, "
                        f"got {value!r}")


def sweep(campaign: str | Path | None = None, *, scenario: str | Path | None = None,
          parameters: Mapping[str, Mapping[str, Any]] | None = None,
          samples: int | None = None, sampling: str | None = None, seed: int | None = None,
          metrics: Sequence[str] | None = None, overrides: Sequence[str] = (),
          fmus: str | None = None, workers: int | None = None, scheduler: str | None = None,
          client=None, connect_timeout: float | None = None,
          tls: Mapping[str, str | Path] | None = None, allowed_failures: int | None = None,
          out: str | Path | bool | None = None, resume: bool = False,
          retry_failed: bool = False, force: bool = False, progress: bool = False,
          plots: bool = False):
    """A robustness campaign on Dask, as ``quadcosim sweep`` runs it: the samples' table.

    The campaign is a campaign file, or a base scenario with uncertain parameters and a
    number of samples; the other arguments override the file's fields (docs/campaigns.md).

    Parameters
    ----------
    campaign : str or Path, optional
        A campaign file (TOML, docs/campaigns.md) or a packaged campaign's name
        (``"paper-inertia"``).
    scenario : str or Path, optional
        The base scenario file (``--scenario``), instead of the campaign file's.
    parameters : mapping, optional
        Uncertain parameters added to (or replacing) the file's, as its ``[parameters]``
        tables: ``{"plant.Ixx": {"distribution": "uniform", "relative": 0.2}}``,
        ``{"plant.m": {"distribution": "normal", "std": 0.02}}``, or an event's field
        (``"events[1].time"``).
    samples, seed : int, optional
        Override the file's number of samples and seed of the sampling.
    sampling : str, optional
        ``"lhs"`` (Latin hypercube, the default) or ``"monte-carlo"``.
    metrics : sequence of str, optional
        The metrics collected (default: the file's, else the headline metrics).
    overrides : sequence of str
        Fixed changes of the base scenario in every sample, as ``--set`` texts
        (``"stop_time=20"``), after the file's ``overrides``.
    fmus : str, optional
        The FMUs' flavour every sample runs (one of :data:`FLAVOURS`, as ``quadcosim sweep
        --fmus``); default the campaign file's ``fmus``, else the base scenario's, else
        ``"pythonfmu"``. ``campaign.json`` records it (``fmus``).
    workers : int, optional
        Worker processes of an embedded local cluster (default: the CPU count).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``, ``tls://HOST:PORT``)
        instead of an embedded cluster; ``tcp://`` is not authenticated
        (docs/reliability.md).
    client : dask.distributed.Client, optional
        A client of yours, used as it is (its scheduler, workers and security settings):
        the campaign runs on it and leaves it, its scheduler and workers running.
    connect_timeout : float, optional
        Time allowed to reach ``scheduler`` and to see its first worker (s; default 5).
    tls : mapping, optional
        PEM files of a ``tls://`` scheduler: ``ca_file``, ``cert`` and ``key`` (default:
        dask's ``distributed.comm.tls`` settings).
    allowed_failures : int, optional
        Worker deaths a sample may cause before it is reported failed (default 0 on the
        embedded cluster, the scheduler's own setting on an existing one).
    out : str, Path or bool, optional
        Keep the campaign's files there (``samples.csv``, ``campaign.json``, the log, with
        ``plots`` the plots and ``campaign.html``); True: where ``quadcosim sweep`` writes
        them by default (the campaign file's ``out``, else ``results/campaigns/<name>/``,
        in the user's data folder outside a project folder). By default they go to a
        temporary folder, removed afterwards.
    resume : bool
        With ``out``: keep the rows it holds and run only the missing samples.
    retry_failed : bool
        With ``resume``: run the failed samples again too.
    force : bool
        Discard a table that ``out`` holds and start over.
    progress : bool
        A progress bar on stderr.
    plots : bool
        Write the campaign's plots into ``out``.

    Returns
    -------
    pandas.DataFrame
        One row per sample, indexed by ``sample``: its key, status, parameter values and
        metrics (None/NaN where a metric is unavailable, with the reason in
        ``campaign.json``). Its ``attrs`` hold ``summary`` (what ``campaign.json`` holds:
        the metrics' percentiles, the failures, the worst samples, the run's statistics),
        ``out_dir`` (the folder, None when it was temporary) and ``files`` (the files
        written there).

    Raises
    ------
    UserError
        Bad input (the campaign file, the options, the output folder).
    SimulationError
        The campaign could not run (a scheduler that cannot be reached, no worker).
    """
    import math
    import tempfile

    import pandas as pd

    from .campaigns.execute import CONNECT_TIMEOUT_S, prepare, run_campaign
    from .campaigns.spec import load_campaign
    from .fileio import check_output_folder
    from .paper.catalogue import find
    from .places import results_root

    chosen = [x for x in (workers, scheduler, client) if x is not None]
    if len(chosen) > 1:
        raise UserError("workers, scheduler and client exclude each other: workers sizes the "
                        "embedded cluster, a scheduler or a client brings its own workers")
    _positive_int("samples", samples)
    _positive_int("workers", workers)
    _positive_int("allowed_failures", allowed_failures, minimum=0)
    if retry_failed and not resume:
        raise UserError("retry_failed: only with resume")
    if resume and force:
        raise UserError("resume and force exclude each other")
    if resume and (out is None or out is False):
        raise UserError("resume: only with out (the folder whose table is resumed)")
    if campaign is None and scenario is None:
        raise UserError("give a campaign (a file or a packaged campaign's name), or a base "
                        "scenario with parameters and samples")
    timeout = CONNECT_TIMEOUT_S if connect_timeout is None else connect_timeout
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not (
            math.isfinite(timeout) and 0 < timeout <= 3600):
        raise UserError(f"connect_timeout: expected a number of seconds in (0, 3600], got "
                        f"{connect_timeout!r}")
    tls = dict(tls or {})
    if set(tls) - set(_TLS_KEYS):
        raise UserError(f"tls: unknown key {sorted(set(tls) - set(_TLS_KEYS))[0]!r} "
                        f"(expected {', '.join(_TLS_KEYS)})")
    tls = {k: None if v is None else str(v) for k, v in tls.items()}
    if any(tls.values()) and not (scheduler or "").startswith("tls://"):
        raise UserError("tls: only with a tls:// scheduler")
    spec = load_campaign(find(campaign, kind="campaign") if campaign is not None else None,
                         scenario=scenario, parameters=dict(parameters or {}),
                         samples=samples, sampling=sampling, seed=seed,
                         metrics=list(metrics) if metrics else None,
                         overrides=list(overrides), fmus=_check_fmus(fmus))
    folder = _output_folder(out, lambda: spec.out or results_root() / "campaigns" / spec.name)
    if folder is not None:
        check_output_folder(folder)  # before anything is computed
    plan = prepare(spec)
    with tempfile.TemporaryDirectory(prefix="quadcosim-sweep-") as temporary:
        done = run_campaign(plan, folder if folder is not None else Path(temporary) / spec.name,
                            scheduler=scheduler, client=client, connect_timeout=timeout,
                            tls=tls or None,
                            n_workers=workers, allowed_failures=allowed_failures,
                            resume=resume, force=force, retry_failed=retry_failed,
                            progress=progress, plots=plots and folder is not None)
    frame = pd.DataFrame(done.rows)
    if "sample" in frame.columns:
        frame = frame.set_index("sample")
    frame.attrs.update(summary=done.summary, out_dir=folder,
                       files=list(done.files) if folder is not None else [])
    return frame


@dataclass(frozen=True)
class LinearModels:
    """The error models and the attitude loop as python-control systems.

    Every system has named inputs, outputs and states, so ``control.margin``,
    ``control.step_response``, ``control.bode_plot`` or ``control.feedback`` apply directly.
    The E-SSPC's models are discrete (dt = its sample time T, s), frozen at the operating
    point; the attitude loop is continuous.

    Attributes
    ----------
    height, xy : control.StateSpace
        The error models of eqs. 22 (corrected) and 23: states (z̃ m, w̃ m/s) and
        (x̃, ũ, ỹ, ṽ) (m, m/s), inputs the thrust error Ũ1 (N) and the virtual-input errors
        (ũx, ũy), outputs the states.
    height_gain, xy_gain : ndarray
        K of the receding-horizon law ũ(k) = −K x̃(k) (eqs. 26/27, first move).
    height_closed, xy_closed : control.StateSpace
        x̃(k+1) = (A − B K) x̃(k) + B d(k), d an input disturbance of the inputs' units.
    height_loop, xy_loop_x, xy_loop_y : control.StateSpace
        The loop broken at the plant input, L(z) = K (zI − A)⁻¹ B (one channel at a time,
        the other closed): ``control.margin`` gives its phase margin (deg) and gain
        crossover (rad/s). Its gain margin there is the spurious crossover of the double
        integrator at z = 1; the upper gain margin is the largest factor k that keeps
        A − k B K stable (what the report gives).
    attitude : control.StateSpace
        The H∞ attitude loop linearised at rest (eqs. 34–41, sign-corrected): states
        (∫e rad·s, e rad, ė rad/s per axis), inputs the disturbance torques τ_d (N·m),
        outputs the angle errors e (rad).
    operating_point : quadcosim.analysis.esspc_loops.OperatingPoint
        Where the E-SSPC's models are frozen (thrust U1 N, angles rad).
    """

    height: Any
    xy: Any
    height_gain: np.ndarray
    xy_gain: np.ndarray
    height_closed: Any
    xy_closed: Any
    height_loop: Any
    xy_loop_x: Any
    xy_loop_y: Any
    attitude: Any
    operating_point: Any


def linear_models(scenario: Scenario | str | Path, *, thrust: float | None = None,
                  tilt: float = 0.0) -> LinearModels:
    """The scenario's E-SSPC error models and attitude loop, linear, for python-control.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario of the project's FMUs (its E-SSPC and H∞ parameters are used).
    thrust : float, optional
        Operating-point thrust U1 (N) of the x–y model; default the nominal hover m g.
    tilt : float
        Operating-point roll (rad) of the height model, in (−π/2, π/2).

    Returns
    -------
    LinearModels

    Raises
    ------
    UserError
        An operating point outside those ranges.
    """
    import control

    from .analysis import attitude as att
    from .analysis import esspc_loops as es
    from .paper.inprocess import closed_loop_config

    config = closed_loop_config(_as_scenario(scenario).structure)
    params = config.esspc
    U1 = params.m * params.g if thrust is None else float(thrust)
    if not (math.isfinite(U1) and U1 > 0.0):
        raise UserError(f"thrust: expected a finite number of N > 0, got {thrust!r}")
    if not (math.isfinite(tilt) and abs(tilt) < math.pi / 2):
        raise UserError(f"tilt: expected a finite angle in (-pi/2, pi/2) rad, got {tilt!r}")
    point = es.OperatingPoint(U1=U1, phi=tilt)
    names = {"height": (["z_err", "w_err"], ["U1_err"]),
             "xy": (["x_err", "u_err", "y_err", "v_err"], ["ux_err", "uy_err"])}
    systems = {}
    for loop, (states, inputs) in names.items():
        plant = es.error_model(loop, params, point)
        K = es.receding_horizon_gain(plant, loop, params)
        named = control.ss(plant.A, plant.B, plant.C, plant.D, dt=plant.dt, states=states,
                           inputs=inputs, outputs=states, name=f"{loop}_error_model")
        closed = control.ss(plant.A - plant.B @ K, plant.B, plant.C, plant.D, dt=plant.dt,
                            states=states, inputs=[f"d_{u}" for u in inputs], outputs=states,
                            name=f"{loop}_closed_loop")
        systems[loop] = (named, K, closed)
        for channel, label in enumerate(inputs):
            L = es._loop_transfer_at_input(plant, K, channel)
            suffix = "" if loop == "height" else f"_{'xy'[channel]}"
            systems[f"{loop}_loop{suffix}"] = control.ss(
                L.A, L.B, L.C, L.D, dt=L.dt, states=states, inputs=[label],
                outputs=[f"K{label}"], name=f"{loop}_loop{suffix}")
    axes = ("phi", "theta", "psi")
    e = att.torque_to_angle_error(config.hinf)
    attitude = control.ss(e.A, e.B, e.C, e.D,
                          states=[f"int_e_{a}" for a in axes] + [f"e_{a}" for a in axes]
                          + [f"de_{a}" for a in axes],
                          inputs=[f"tau_d_{a}" for a in axes], outputs=[f"e_{a}" for a in axes],
                          name="attitude_loop")
    return LinearModels(systems["height"][0], systems["xy"][0], systems["height"][1],
                        systems["xy"][1], systems["height"][2], systems["xy"][2],
                        systems["height_loop"], systems["xy_loop_x"], systems["xy_loop_y"],
                        attitude, point)


def report(scenario: Scenario | str | Path = "paper", variants: Sequence = (
        "paper-inertia-plus20", "paper-inertia-minus20"), *, format: str = "md",
        out: str | Path | None = None, thrust: float | None = None, tilt: float = 0.0,
        gamma: float | None = None, tilt_limit: float = math.radians(80.0),
        progress: bool = False):
    """The linear stability report of a scenario, as ``quadcosim report`` builds it.

    Parameters
    ----------
    scenario : Scenario, str or Path
        The scenario analysed (default the paper's).
    variants : sequence of Scenario, str or Path
        Scenarios whose plant inertia gives the attitude loop's robustness cases (default
        the paper's ±20 % variants).
    format : str
        ``"md"`` or ``"html"``: the format written into ``out``.
    out : str or Path, optional
        Also write the report there (``report.md`` or ``report.html``, ``report.json``,
        the figures); by default nothing is written.
    thrust : float, optional
        Operating-point thrust of the E-SSPC error models (N); default hover.
    tilt : float
        Operating-point roll (rad), in (−π/2, π/2).
    gamma : float, optional
        Design attenuation level γ of the H∞ loop, > ω_u (default 1).
    tilt_limit : float
        Largest tilt of the envelope grid (rad), in (0, π/2).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    quadcosim.analysis.report.Report
        ``data`` (every number, the verdicts under ``"verdicts"``) and ``figures`` (PNG
        bytes by file name); ``markdown()`` / ``html()`` render it, and a notebook shows it.

    Raises
    ------
    UserError
        Bad input (format, operating point, scenarios, an output folder that cannot be
        one).
    """
    from .analysis.cli import report_options
    from .analysis.report import build_report, write_report
    from .fileio import check_output_folder

    if format not in ("md", "html"):
        raise UserError(f"format: expected 'md' or 'html', got {format!r}")
    folder = None if out is None else Path(out)
    if folder is not None:
        check_output_folder(folder)  # before the analysis, which takes a while
    main = _as_scenario(scenario)
    others = [_as_scenario(v).structure for v in variants]
    options = report_options(main.structure, others, thrust=thrust, tilt=tilt,
                             gamma=gamma, tilt_limit=tilt_limit, progress=progress)
    built = build_report(options)
    if folder is not None:
        write_report(built, folder, format)
    return built


def export_ssp(scenario: Scenario | str | Path, path: str | Path | None = None, *,
               connectors: str = "all") -> Path:
    """The scenario as an SSP 1.0 archive for other FMI tools, as ``quadcosim export-ssp``
    writes it (docs/interop.md).

    The archive holds ``SystemStructure.ssd`` (components, connectors, connections, units,
    the default experiment, quadcosim's multi-rate and scenario annotations), one ``.ssv``
    parameter set per instance, and the FMUs under ``resources/``.

    Parameters
    ----------
    scenario : Scenario, str or Path
        From :func:`load_scenario` (its changes, algorithm and FMUs' flavour are exported),
        or what it takes. Its FMUs must be FMI 2.0 (``fmus="pythonfmu"`` or ``"native"``):
        SSP 1.0 holds no FMI 3.0 FMU.
    path : str or Path, optional
        The archive to write (replaced atomically); default ``<scenario name>.ssp`` in the
        working folder.
    connectors : str
        ``"all"``: every input, output and parameter of each FMU; ``"connected"``: the
        unconnected inputs left out (as FMPy 0.3.32's SSP simulation needs).

    Returns
    -------
    Path
        The archive written.

    Raises
    ------
    UserError
        Bad input (an FMI 3.0 FMU, an unknown connectors mode, a path that is a folder).
    """
    from .interop.export import export_ssp as write_archive

    structure = _as_scenario(scenario).structure
    target = Path(path) if path is not None else Path(f"{structure.name}.ssp")
    return write_archive(structure, target, connectors=connectors)


__all__ = ["FLAVOURS", "LinearModels", "Result", "Scenario", "export_ssp", "inprocess",
           "linear_models", "load_scenario", "report", "simulate", "sweep"]
