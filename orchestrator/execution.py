"""Execution: one co-simulation run — the step loop and the run's files.

:class:`Execution` is libcosim's ``execution``: it owns the slaves, the algorithm, the
manipulators and the observers, and :meth:`Execution.step` is its whole contract —
manipulators, then the algorithm, then the observers::

    def step(self):
        k, t = self.k, self.time
        for manipulator in self.manipulators: manipulator.step_commencing(k, t)
        self.algorithm.do_step(k, t)
        self._record(k, t)                       # a row into the recording block
        for observer in self.stepping: observer.step_complete(k, t, bus)
        self.algorithm.publish(k + 1)            # continuous outputs now belong to t_k+1
        self.k = k + 1

:meth:`Execution.run` takes these steps one by one while a manipulator acts at every step or
an observer watches every step (``step_complete``). Otherwise it hands the runs of steps in
between to the algorithm's compiled :meth:`~.algorithm.FixedStepAlgorithm.run_steps`, which
does the same work (recording into the block and the check for NaN and inf included) without
the interpreter between steps, up to the next step at which a manipulator acts
(:meth:`~.manipulators.Manipulator.next_step`) or a full block: the same bits (tested).

:func:`run` is the Python API behind ``quadcosim run``: it instantiates the FMUs of a
resolved :class:`~.structure.Scenario`, runs the execution with the standard observers
(results table, progress bar, non-finite guard) and the caller's, and leaves
``results.csv`` (or ``.parquet``) and ``summary.json`` in the output folder — or, when the
run fails or is interrupted, the partial table and ``summary.partial.json`` marked
``"status": "incomplete"`` (the files of an earlier complete run in the folder are left as
they were). The folder is locked for the run: a second run into it is refused.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time as _time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadcosim import signals
from quadcosim.errors import Interrupted, SimulationError, UserError, exception_line
from quadcosim.fileio import check_output_folder, json_ready, write_json_atomic

from .algorithm import NOT_FINITE, FixedStepAlgorithm, stepping_order
from .manipulators import Manipulator, ScenarioEvents
from .observers import NonFiniteGuard, Observer, ProgressBar, TableCollector, TableRecorder
from .slave import Slave, SlaveProtocol
from .structure import Scenario

#: Recorded rows handed to the observers at a time (bounded memory, cheap per row).
BLOCK_ROWS = 512
STALE_FILES = ("results.csv.partial", "results.parquet.partial", "summary.partial.json")


def _overrides(cls, name: str) -> bool:
    return getattr(type(cls), name) is not getattr(Observer, name)


class Execution:
    """A scenario's slaves stepped by its algorithm, with manipulators and observers.

    Parameters
    ----------
    scenario : Scenario
    slaves : mapping of str to SlaveProtocol
        One instantiated slave per instance.
    manipulators : sequence of Manipulator
        Called before each step, after the scenario's events.
    observers : sequence of Observer
        Called after each step and with the recorded rows.
    """

    def __init__(self, scenario: Scenario, slaves: Mapping[str, SlaveProtocol],
                 manipulators: Sequence[Manipulator] = (), observers: Sequence[Observer] = ()):
        self.scenario = scenario
        self.order, self.order_warnings = stepping_order(scenario)
        self.algorithm = FixedStepAlgorithm(scenario, slaves, self.order)
        self.events = ScenarioEvents()
        self.manipulators = [self.events, *manipulators]
        self.observers = list(observers)
        self.stepping = [o for o in self.observers if _overrides(o, "step_complete")]
        self.advancing = [o for o in self.observers if _overrides(o, "advanced")]
        self.finite_watchers = [o for o in self.observers if _overrides(o, "not_finite")]
        self.recording = [o for o in self.observers if _overrides(o, "recorded")]
        self.columns = list(scenario.recording.columns)
        self.n_rows = scenario.n_steps // scenario.recording.every + 1
        bus = self.algorithm.bus
        self._record_index = np.array([bus.index[v] for v in scenario.recording.variables],
                                      dtype=np.intp)
        self._block = np.zeros((BLOCK_ROWS, len(self.columns)))
        # the recorded part of each block row, as views made once (the step records into one)
        self._block_rows = [self._block[i, 1:] for i in range(BLOCK_ROWS)]
        self._block_time = self._block[:, 0]
        self._every = scenario.recording.every
        self._bus_values = bus.values  # the one array of the bus (the compiled stepper's too)
        self._zeros = np.zeros(bus.values.size)
        self._filled = 0
        self.rows = 0
        self.k = 0
        self.recording_time = dict.fromkeys((type(o).__name__ for o in self.recording), 0.0)

    @property
    def time(self) -> float:
        """The current communication point t_k (s)."""
        return self.scenario.time_at(self.k)

    def start(self) -> None:
        """Attach the manipulators and start the observers (the instances are initialised)."""
        self._due = [self.k] * len(self.manipulators)  # each one's next step (_run_steps)
        for manipulator in self.manipulators:
            manipulator.attach(self)
        for observer in self.observers:
            observer.started(self)

    def step(self) -> None:
        """One macro step: manipulators → algorithm → observers (module docstring)."""
        k = self.k
        t = self.scenario.time_at(k)
        for manipulator in self.manipulators:
            manipulator.step_commencing(k, t)
        self._step_instances(k, t)

    def _step_instances(self, k: int, t: float) -> None:
        """Step k after its manipulators: algorithm → observers → publish for t_k+1."""
        self.algorithm.do_step(k, t)
        self._observe(k, t)
        self.algorithm.publish(k + 1)
        self.k = k + 1

    def _observe(self, k: int, t: float) -> None:
        bus = self._bus_values
        if k % self._every == 0:
            filled = self._filled
            self._block_time[filled] = t
            bus.take(self._record_index, out=self._block_rows[filled])
            self._filled = filled + 1
            self.rows += 1
            if filled + 1 == BLOCK_ROWS:
                self.flush()
        # 0·x is 0 for every finite x and NaN for NaN and ±inf: one dot product per step
        if self.finite_watchers and bus.dot(self._zeros) != 0.0:
            self._not_finite(k, t)
        for observer in self.stepping:
            observer.step_complete(k, t, bus)

    def _not_finite(self, k: int, t: float) -> None:
        for observer in self.finite_watchers:
            observer.not_finite(k, t, self._bus_values)

    def _run_steps(self, n: int) -> None:
        """Steps from k: the manipulators at t_k, then compiled steps until a manipulator
        acts again, the block is full or t_n (the module docstring)."""
        k, due = self.k, self._due
        for i, manipulator in enumerate(self.manipulators):
            if due[i] <= k:
                manipulator.step_commencing(k, self.scenario.time_at(k))
                due[i] = manipulator.next_step(k + 1)
        algorithm = self.algorithm
        if not algorithm.compiled:  # a manipulator has just altered a connection
            self._step_instances(k, self.scenario.time_at(k))
            return
        end = min(n, k + BLOCK_ROWS, *due)
        k, filled, code = algorithm.run_steps(k, max(end, k + 1), self._block, self._filled,
                                              self._record_index, self._every,
                                              bool(self.finite_watchers))
        self.rows += filled - self._filled
        self._filled, self.k = filled, k
        if filled == BLOCK_ROWS:
            self.flush()
        if code == NOT_FINITE:  # step k is recorded; its observers, then its publish
            self._not_finite(k, self.scenario.time_at(k))
            algorithm.publish(k + 1)
            self.k = k + 1
        elif code >= 0:
            algorithm.raise_failure(code, self.scenario.time_at(k))

    def flush(self) -> None:
        """Hand the recorded rows not yet seen to the observers (each one's time is kept in
        :attr:`recording_time`, s)."""
        if self._filled:
            rows = self._block[:self._filled]
            self._filled = 0
            perf = _time.perf_counter
            for observer in self.recording:
                start = perf()
                observer.recorded(rows)
                self.recording_time[type(observer).__name__] += perf() - start

    def finish(self) -> None:
        """The stop time t_n: manipulators and observers once more, without stepping."""
        k = self.k
        t = self.scenario.time_at(k)
        for manipulator in self.manipulators:
            manipulator.step_commencing(k, t)
        self._observe(k, t)
        self.flush()

    def run(self) -> None:
        """Step to the stop time. SIGINT/SIGTERM stop it at a step boundary (Interrupted)."""
        n = self.scenario.n_steps
        check, time_at, advancing = signals.check, self.scenario.time_at, self.advancing
        step = self.step if self.stepping or not self.algorithm.compiled else None
        # invalid="ignore": the non-finite check's 0·x is NaN for x = ±inf, which it reports
        with signals.deferred(), np.errstate(invalid="ignore"):
            while self.k < n:
                if step is None:
                    self._run_steps(n)
                else:
                    step()
                t = time_at(self.k)  # self.time, without the property's call
                for observer in advancing:
                    observer.advanced(self.k, t)
                check(t)
            self.finish()
        check(self.time)


@dataclass
class RunResult:
    """What a co-simulation run produced.

    Attributes
    ----------
    complete : bool
        False when the run stopped early.
    summary : dict
        What ``summary.json`` holds: run statistics, status, the observers' entries.
    out_dir : Path or None
        Output folder (None when nothing was written).
    files : list of str
        Files written in ``out_dir``.
    time : ndarray
        Recorded instants (s), when the run was asked to ``collect`` the table (else empty).
    columns : dict of str to ndarray
        ``instance.variable`` → values, likewise.
    """

    complete: bool
    summary: dict
    out_dir: Path | None = None
    files: list[str] = field(default_factory=list)
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "time" else self.columns[name]

    def to_structured(self) -> np.ndarray:
        """The collected table as a numpy structured array with fields ``time``, ``plant.x`` …"""
        names = ["time", *self.columns]
        table = np.empty(self.time.size, dtype=[(n, "f8") for n in names])
        for name in names:
            table[name] = self[name]
        return table


@contextlib.contextmanager
def locked_output_folder(out_dir: Path):
    """Create ``out_dir`` if needed and hold an exclusive lock on it for the block.

    Parameters
    ----------
    out_dir : Path
        The run's output folder.

    Notes
    -----
    The lock is ``flock`` on the folder itself (no lock file is left behind; the kernel
    releases it when the process ends, however it ends).

    Raises
    ------
    UserError
        The folder cannot be created, or another run holds its lock.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as exc:
        raise UserError(f"--out {out_dir}: cannot write there ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"--out {out_dir}: another quadcosim run is writing there; wait "
                            f"for it or choose another --out") from None
        yield out_dir
    finally:
        os.close(fd)  # releases the lock


def _free(slaves: dict[str, SlaveProtocol]) -> None:
    for slave in slaves.values():
        try:
            slave.free()
        except Exception:  # freeing a failed FMU must not hide the original error
            pass
    slaves.clear()


def _base_summary(execution: Execution) -> dict:
    scenario = execution.scenario
    return {
        "scenario": scenario.name, "file": str(scenario.origin),
        "overrides": list(scenario.overrides), "algorithm": scenario.algorithm,
        "order": execution.order, "order_warnings": execution.order_warnings,
        "start_time_s": scenario.start_time, "stop_time_s": scenario.stop_time,
        "base_step_s": scenario.base_step,
        "instances": {name: {"fmu": str(inst.fmu.path), "step_s": inst.step,
                             "sampled_data": inst.sampled_data,
                             "parameters": dict(inst.parameters)}
                      for name, inst in scenario.instances.items()},
        "connections": [str(c) for c in scenario.connections],
        "events": [{"time_s": e.time, "variable": ".".join(e.variable), "action": e.action,
                    "value": e.value, "duration_s": e.duration} for e in scenario.events],
    }


def _run_statistics(execution: Execution, slaves, setup_time: float, loop_time: float) -> dict:
    stats = execution.algorithm.statistics()
    fmu_time = {name: time for name, (time, _) in stats.items()}
    fmu_total = sum(fmu_time.values())
    simulated = execution.time - execution.scenario.start_time
    master = loop_time - fmu_total
    return {
        "wall_time_s": None, "setup_time_s": setup_time, "loop_time_s": loop_time,
        "simulated_time_s": simulated,
        "real_time_factor": simulated / loop_time if loop_time > 0 else None,
        "fmu_time_s": fmu_time, "fmu_time_total_s": fmu_total, "master_time_s": master,
        "master_overhead_fraction": master / loop_time if loop_time else None,
        "writer_time_s": 0.0, "steps": {name: calls for name, (_, calls) in stats.items()},
        "rows": execution.rows,
        "fmu_warnings": {name: slave.warnings for name, slave in slaves.items()},
        "applied_events": execution.events.applied,
        "observer_time_s": dict(execution.recording_time),
    }


def run(scenario: Scenario, out: str | Path | None = None, *,
        observers: Sequence[Observer] = (), manipulators: Sequence[Manipulator] = (),
        progress: bool = False, write: bool = True, collect: bool = False,
        slave_factory: Callable[..., SlaveProtocol] = Slave) -> RunResult:
    """Co-simulate a resolved scenario.

    Parameters
    ----------
    scenario : Scenario
        From :func:`~.resolve.resolve_scenario` / :func:`~.resolve.load_scenario`.
    out : str or Path, optional
        Output folder; default the scenario's ``out``, else ``results/<name>/``.
    observers : sequence of Observer
        Added to the standard ones (table, progress, non-finite guard).
    manipulators : sequence of Manipulator
        Added after the scenario's events.
    progress : bool
        Show a progress bar (simulated time, ETA) on stderr.
    write : bool
        False runs without a folder (no table file, no summary file).
    collect : bool
        Keep the table in memory (``RunResult.time`` / ``columns``); memory grows with the run.
    slave_factory : callable
        Instance → slave (default :class:`~.slave.Slave`: FMPy, FMI 2.0 or 3.0 by the
        instance's FMU).

    Returns
    -------
    RunResult

    Raises
    ------
    UserError
        Bad input, before anything is written.
    SimulationError
        An FMU failed or the run diverged; ``exc.result`` holds the partial RunResult.
    Interrupted
        SIGINT/SIGTERM; ``exc.result`` holds the partial RunResult.
    """
    wall_start = _time.perf_counter()
    out_dir = scenario.output_folder(out)
    if write:
        check_output_folder(out_dir)
    return _run_in(scenario, out_dir if write else None, list(observers), list(manipulators),
                   progress, collect, slave_factory, wall_start)


def _run_in(scenario, out_dir, observers, manipulators, progress, collect, slave_factory,
            wall_start) -> RunResult:
    collector = TableCollector() if collect else None
    recorder = TableRecorder(out_dir, scenario.recording.format) if out_dir else None
    standard = [o for o in (recorder, collector) if o is not None]
    # a disabled bar is left out: every observer with step_complete costs a call per step
    standard += [ProgressBar()] if progress else []
    standard += [NonFiniteGuard()]
    slaves: dict[str, SlaveProtocol] = {}
    execution = None
    # From the loading of the FMUs to the last file, SIGINT/SIGTERM wait for the next check:
    # before the first file that is the check below; once the table exists, a step boundary
    # or the end, so the files of the run are always written whole (the table renamed, the
    # summary or the partial summary beside it). The output folder stays locked to the end.
    with signals.deferred(), contextlib.ExitStack() as folder:
        try:
            for name in scenario.instances:
                slaves[name] = slave_factory(scenario.instances[name])
            execution = Execution(scenario, slaves, manipulators, standard + observers)
            execution.algorithm.initialize()
            signals.check(scenario.start_time)
            # Nothing is written before the FMUs are up: bad input leaves the folder untouched.
            if out_dir is not None:
                folder.enter_context(locked_output_folder(out_dir))
            execution.start()
        except BaseException as exc:
            if execution is not None:
                for observer in execution.observers:
                    with contextlib.suppress(Exception):
                        observer.finished(execution, False)
            _free(slaves)
            if isinstance(exc, SimulationError):
                # an FMU that rejects its parameters or start values: the input was bad
                raise UserError(str(exc)) from None
            if isinstance(exc, OSError) and out_dir is not None:  # the table cannot be created
                raise UserError(f"--out {out_dir}: cannot write the results there "
                                f"({exc.strerror or exc})") from None
            raise
        setup_time = _time.perf_counter() - wall_start
        return _finish_run(scenario, out_dir, execution, slaves, recorder, collector,
                           setup_time, wall_start)


def _finish_run(scenario, out_dir, execution, slaves, recorder, collector, setup_time,
                wall_start) -> RunResult:
    error: BaseException | None = None
    loop_start = _time.perf_counter()
    try:
        execution.run()
    except BaseException as exc:  # FMU failure, divergence, a signal: keep what was recorded
        error = exc if not isinstance(exc, KeyboardInterrupt) else Interrupted(
            f"interrupted (SIGINT) at t = {execution.time:.6g} s", time=execution.time)
        with contextlib.suppress(Exception):
            execution.flush()
        if isinstance(error, OSError):  # writing the table failed: a full disk, a quota
            error = SimulationError(f"{out_dir}: cannot write the results "
                                    f"({error.strerror or error}) at t = "
                                    f"{execution.time:.6g} s", time=execution.time)
    loop_time = _time.perf_counter() - loop_start
    summary = _base_summary(execution)
    summary["run"] = _run_statistics(execution, slaves, setup_time, loop_time)
    _free(slaves)
    complete = error is None
    failures: list[BaseException] = []
    for observer in execution.observers:  # the table first: nothing computed is lost
        try:
            observer.finished(execution, complete)
            observer.contribute(summary)
        except Exception as exc:  # noqa: PERF203 - each observer's failure is reported
            failures.append(exc)
            summary.setdefault("observer_errors", []).append(exception_line(exc))
    result = RunResult(complete, summary, out_dir)
    if collector is not None:
        result.time, result.columns = collector.time, collector.columns
    if error is not None:
        summary["status"] = "incomplete"
        summary["error"] = " ".join(str(error).split()) if isinstance(
            error, (UserError, SimulationError, Interrupted)) else exception_line(error)
        if isinstance(error, Interrupted):
            summary["interrupted_at_s"] = execution.time
    else:
        summary["status"] = "complete"
    summary["run"]["wall_time_s"] = _time.perf_counter() - wall_start
    if out_dir is not None:
        name = "summary.json" if complete else "summary.partial.json"
        result.files = [*summary.get("files", []), name]
        summary["files"] = result.files
        if complete and recorder is not None:
            recorder.commit()  # the table, then at once its summary (TableRecorder)
        try:
            write_json_atomic(out_dir / name, json_ready(summary))
        except OSError as exc:
            if complete:
                raise SimulationError(f"{out_dir}: cannot write {name} "
                                      f"({exc.strerror or exc})") from None
            name = None  # a failed run's partial summary: the first error is the news
        if complete:
            for stale in STALE_FILES:
                (out_dir / stale).unlink(missing_ok=True)
    late = None  # a signal after the last step, held until the files were written
    try:
        signals.check()
    except Interrupted as exc:
        late = exc
    if error is not None:
        where = f"; partial results in {out_dir}" if out_dir is not None else ""
        if out_dir is not None and name is None:
            where += " (no summary.partial.json: it could not be written)"
        if isinstance(error, SimulationError):
            raised = SimulationError(f"{error}{where}", instance=error.instance,
                                     function=error.function, status=error.status,
                                     time=error.time, log=error.log)
        elif isinstance(error, Interrupted):
            raised = Interrupted(f"{error}{where}", error.signal_number, execution.time)
        else:
            raise error
        raised.result = result
        raise raised from None
    if late is not None:  # the run completed and its files are whole; say so
        where = f"; results in {out_dir}" if out_dir is not None else ""
        raise Interrupted(f"{late} after the run had completed{where}", late.signal_number,
                          execution.time)
    if failures:
        if isinstance(failures[0], OSError):  # an observer could not write its files
            raise SimulationError(f"{out_dir}: cannot write the results "
                                  f"({failures[0].strerror or failures[0]})")
        raise failures[0]
    return result


__all__ = ["BLOCK_ROWS", "Execution", "RunResult", "locked_output_folder", "run"]
