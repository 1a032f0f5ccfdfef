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

    def with_changes(self, changes: Mapping[str, Any] | None = None, **fields) -> Scenario:
        """A copy with parameters, start values or top-level fields changed.

        Parameters
        ----------
        changes : mapping, optional
            ``{"plant.Ixx": 0.005, "mpc.sample_time": 0.1, "stop_time": 20.0,
            "events": []}``: instance values by ``instance.variable``, top-level fields by
            name, each as ``quadcosim run --set`` takes them.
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
        return _load(self.source, self.changes + _change_texts({**(changes or {}), **fields}),
                     self.algorithm_choice, self.fmus_choice)


def _change_texts(changes: Mapping[str, Any]) -> tuple[str, ...]:
    from .orchestrator.parse import toml_literal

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


def load_scenario(name_or_path: str | Path, *, algorithm: str | None = None,
                  fmus: str | None = None, **changes) -> Scenario:
    """A scenario file, or a packaged scenario by name, resolved as ``quadcosim run`` does.

    Parameters
    ----------
    name_or_path : str or Path
        A TOML scenario, an SSP archive, or a name that ``quadcosim scenarios`` lists
        (``"paper"``, ``"enhanced"``, ``"tracking/circle-enhanced"``).
    algorithm : str, optional
        ``"gauss-seidel"`` or ``"jacobi"`` (default: the file's).
    fmus : str, optional
        The FMUs' flavour, one of :data:`FLAVOURS` (default: the file's ``fmus`` field, else
        ``"pythonfmu"``); only that flavour is built. :func:`simulate` can run another.
    **changes
        Top-level fields to change (``stop_time=10.0``); instance values with
        :meth:`Scenario.with_changes`.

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

    return _load(find(name_or_path), _change_texts(changes), algorithm, _check_fmus(fmus))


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


def simulate(scenario: Scenario | str | Path, fmus: str | None = None, *,
             algorithm: str | None = None, out: str | Path | None = None,
             progress: bool = False, plots: bool = False) -> Result:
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
    out : str or Path, optional
        Also write ``results.csv``, ``summary.json`` (and with ``plots`` the PNG figures)
        into this folder, as ``quadcosim run --out`` does; by default nothing is written.
    progress : bool
        A progress bar on stderr.
    plots : bool
        Write the PNG figures into ``out``.

    Returns
    -------
    Result
        Every recorded row; the same values as the command's ``results.csv``.

    Raises
    ------
    UserError
        Bad input (an unknown flavour, a bad scenario).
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
    done = run(structure, out=out, progress=progress, plots=plots and out is not None,
               write=out is not None, collect=True)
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


def sweep(campaign: str | Path, *, workers: int | None = None, scheduler: str | None = None,
          client=None, samples: int | None = None, seed: int | None = None,
          fmus: str | None = None, out: str | Path | None = None, resume: bool = False,
          progress: bool = False, plots: bool = False):
    """A robustness campaign on Dask, as ``quadcosim sweep`` runs it: the samples' table.

    Parameters
    ----------
    campaign : str or Path
        A campaign file (TOML, docs/campaigns.md) or a packaged campaign's name
        (``"paper-inertia"``).
    workers : int, optional
        Worker processes of an embedded local cluster (default: the CPU count).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``, ``tls://HOST:PORT``)
        instead of an embedded cluster.
    client : dask.distributed.Client, optional
        A client of yours: the campaign runs on its scheduler (and its workers), which it
        leaves running.
    samples, seed : int, optional
        Override the file's number of samples and seed.
    fmus : str, optional
        The FMUs' flavour every sample runs (one of :data:`FLAVOURS`, as ``quadcosim sweep
        --fmus``); default the campaign file's ``fmus``, else the base scenario's, else
        ``"pythonfmu"``. ``campaign.json`` records it (``fmus``).
    out : str or Path, optional
        Keep the campaign's files there (``samples.csv``, ``campaign.json``, the log, with
        ``plots`` the plots); by default they go to a temporary folder, removed afterwards.
    resume : bool
        With ``out``: keep the rows it holds and run only the missing samples.
    progress : bool
        A progress bar on stderr.
    plots : bool
        Write the campaign's plots into ``out``.

    Returns
    -------
    pandas.DataFrame
        One row per sample, indexed by ``sample``: its key, status, parameter values and
        metrics (None/NaN where a metric is unavailable, with the reason in
        ``campaign.json``).

    Raises
    ------
    UserError
        Bad input (the campaign file, the options, an unreachable scheduler).
    """
    import tempfile

    import pandas as pd

    from .campaigns.execute import prepare, run_campaign
    from .campaigns.spec import load_campaign
    from .paper.catalogue import find

    chosen = [x for x in (workers, scheduler, client) if x is not None]
    if len(chosen) > 1:
        raise UserError("workers, scheduler and client exclude each other: workers sizes the "
                        "embedded cluster, a scheduler or a client brings its own workers")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise UserError(f"workers: expected an integer >= 1, got {workers!r}")
    if resume and out is None:
        raise UserError("resume: only with out (the folder whose table is resumed)")
    if client is not None:
        scheduler = client.scheduler.address
    spec = load_campaign(find(campaign, kind="campaign"), samples=samples, seed=seed,
                         fmus=_check_fmus(fmus))
    plan = prepare(spec)
    with tempfile.TemporaryDirectory(prefix="quadcosim-sweep-") as temporary:
        folder = Path(out) if out is not None else Path(temporary) / spec.name
        done = run_campaign(plan, folder, scheduler=scheduler, n_workers=workers,
                            resume=resume, progress=progress, plots=plots and out is not None)
    frame = pd.DataFrame(done.rows)
    return frame.set_index("sample") if "sample" in frame.columns else frame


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
        Bad input (format, operating point, scenarios).
    """
    if format not in ("md", "html"):
        raise UserError(f"format: expected 'md' or 'html', got {format!r}")
    from .analysis.cli import report_options
    from .analysis.report import build_report, write_report

    main = _as_scenario(scenario)
    others = [_as_scenario(v).structure for v in variants]
    options = report_options(main.structure, others, thrust=thrust, tilt=tilt,
                             gamma=gamma, tilt_limit=tilt_limit, progress=progress)
    built = build_report(options)
    if out is not None:
        from .fileio import check_output_folder

        check_output_folder(Path(out))
        write_report(built, Path(out), format)
    return built


__all__ = ["FLAVOURS", "LinearModels", "Result", "Scenario", "inprocess", "linear_models",
           "load_scenario", "report", "simulate", "sweep"]
