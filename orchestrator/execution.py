"""Execution: one co-simulation run of a scenario, from the file to the results folder.

:func:`run` is the Python API that ``quadcosim run`` calls: load and validate the scenario
(building the project's FMUs when needed), instantiate the FMUs, step them with the
scenario's algorithm, record, and leave ``results.csv``, ``summary.json`` and the plots in
the output folder.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadcosim.errors import UserError

from .algorithm import FixedStepMaster, stepping_order
from .observers import ProgressBar, TableWriter, plot_results, write_summary
from .scenario import Scenario, load_scenario
from .slave import SimulationError, Slave

TRAJECTORY_PARAMETERS = {"center_x": "traj_center_x", "center_y": "traj_center_y",
                         "z0": "traj_z0", "radius": "traj_radius", "omega": "traj_omega",
                         "climb_rate": "traj_climb_rate", "yaw": "traj_yaw"}


@dataclass
class RunResult:
    """A recorded co-simulation run.

    Attributes
    ----------
    time : ndarray of shape (n,)
        Recorded instants (s).
    columns : dict of str to ndarray of shape (n,)
        ``instance.variable`` → values (SI units), in the table's column order.
    complete : bool
        False when the run stopped early (the arrays hold the rows recorded until then).
    summary : dict
        What ``summary.json`` holds: run statistics, metrics, status.
    out_dir : Path or None
        Output folder (None when nothing was written).
    files : list of str
        Files written in ``out_dir``.
    """

    time: np.ndarray
    columns: dict[str, np.ndarray]
    complete: bool
    summary: dict
    out_dir: Path | None = None
    files: list[str] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "time" else self.columns[name]

    def to_structured(self) -> np.ndarray:
        """The table as a numpy structured array with fields ``time``, ``plant.x`` …"""
        names = ["time", *self.columns]
        table = np.empty(self.time.size, dtype=[(n, "f8") for n in names])
        for name in names:
            table[name] = self[name]
        return table


def _value(scenario: Scenario, instance: str, name: str):
    inst = scenario.instances[instance]
    return inst.parameters.get(name, inst.variables[name].start)


def reference_trajectory(scenario: Scenario, mpc: str = "mpc"):
    """The E-SSPC instance's reference trajectory, from its parameters (None if it has none)."""
    from quadcosim.models.trajectories import TrajectorySpec

    inst = scenario.instances.get(mpc)
    if inst is None or "trajectory" not in inst.variables:
        return None
    kwargs = {key: float(_value(scenario, mpc, name)) for key, name in
              TRAJECTORY_PARAMETERS.items() if name in inst.variables}
    kind = str(_value(scenario, mpc, "trajectory"))
    if kind == "waypoints" and "waypoints_file" in inst.variables:
        path = Path(str(_value(scenario, mpc, "waypoints_file")))
        path = path if path.is_absolute() else scenario.path.parent / path
        kwargs.update(waypoints_csv=path.read_text(encoding="utf-8"), source=str(path))
    return TrajectorySpec(kind=kind, **kwargs).build()


def _metrics(scenario: Scenario, time: np.ndarray, columns: dict) -> tuple[dict | None, str]:
    """tracking_metrics of the run, or None and the reason it was not computed."""
    from quadcosim.models.metrics import tracking_metrics
    from quadcosim.models.parameters import DisturbanceStep

    config = scenario.metrics
    names = {role: config.get(role, role) for role in ("plant", "mpc", "hinf")}
    if not config.get("enabled", True):
        return None, "disabled in the scenario"
    needed = ([f"{names['plant']}.{a}" for a in ("x", "y", "z", "phi", "theta", "psi")]
              + [f"{names['hinf']}.{a}_d" for a in ("phi", "theta", "psi")]
              + [f"{names['hinf']}.tau_{a}" for a in ("phi", "theta", "psi")]
              + [f"{names['mpc']}.U1"])
    missing = [c for c in needed if c not in columns]
    trajectory = reference_trajectory(scenario, names["mpc"]) if not missing else None
    if missing or trajectory is None:
        return None, ("columns not recorded: " + ", ".join(missing) if missing
                      else f"instance {names['mpc']!r} has no trajectory parameters")
    disturbances = [DisturbanceStep(e.time, e.variable[1], e.value) for e in scenario.events
                    if e.action == "set" and e.variable[0] == names["plant"]
                    and e.variable[1].startswith("dist_")]
    window = tuple(config.get("window", (10.0, 40.0)))
    if time[-1] < window[0]:
        window = (float(time[0]), float(time[-1]))
    metrics = tracking_metrics(time, columns, trajectory, disturbances, window=window,
                               tolerance=config.get("tolerance", 0.01), **names)
    return metrics, ""


def run(scenario: str | Path | Scenario, out: str | Path | None = None,
        overrides: list[str] | tuple[str, ...] = (), algorithm: str | None = None,
        progress: bool = False, plots: bool | None = None, write: bool = True) -> RunResult:
    """Co-simulate a scenario.

    Parameters
    ----------
    scenario : str, Path or Scenario
        A scenario file, or one already loaded with :func:`load_scenario`.
    out : str or Path, optional
        Output folder; default the scenario's ``out``, else ``results/<name>/``.
    overrides : sequence of str
        ``inst.var=value`` or ``field=value`` (files only; see :func:`load_scenario`).
    algorithm : str, optional
        ``gauss-seidel`` or ``jacobi``, overriding the scenario (files only).
    progress : bool
        Show a progress bar (simulated time, ETA) on stderr.
    plots : bool, optional
        Write the PNG plots; default the scenario's ``record.plots``.
    write : bool
        False runs in memory only (no folder, no table file, no plots).

    Returns
    -------
    RunResult

    Raises
    ------
    UserError
        Bad input, before anything is written.
    SimulationError
        An FMU failed during the run; ``exc.result`` holds the partial result, and the
        partial table and ``summary.partial.json`` are in the output folder.
    """
    wall_start = _time.perf_counter()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides, algorithm)
    elif overrides or algorithm:
        raise UserError("overrides and algorithm apply to a scenario file; load_scenario() "
                        "takes them for a loaded Scenario")
    order, order_warnings = stepping_order(scenario)
    out_dir = Path(out) if out is not None else (scenario.out or Path("results") / scenario.name)
    if write and scenario.record_format == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise UserError(f"{scenario.path}: record.format: 'parquet' needs pyarrow, which is "
                            f"not installed (pip install pyarrow); or use 'csv'") from None
    if write and out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: exists and is not a folder")
    columns = ["time"] + [".".join(v) for v in scenario.record_variables]
    n_rows = scenario.n_steps // scenario.record_every + 1
    table = np.full((n_rows, len(columns)), np.nan)
    summary = {
        "scenario": scenario.name, "file": str(scenario.path), "overrides": scenario.overrides,
        "algorithm": scenario.algorithm, "order": order, "order_warnings": order_warnings,
        "start_time_s": scenario.start_time, "stop_time_s": scenario.stop_time,
        "base_step_s": scenario.base_step,
        "instances": {name: {"fmu": str(inst.fmu_path), "step_s": inst.step,
                             "sampled_data": inst.sampled_data, "parameters": inst.parameters}
                      for name, inst in scenario.instances.items()},
        "connections": [str(c) for c in scenario.connections],
        "events": [{"time_s": e.time, "variable": ".".join(e.variable), "action": e.action,
                    "value": e.value, "duration_s": e.duration} for e in scenario.events],
    }
    slaves: dict[str, Slave] = {}
    try:
        for name in order:
            slaves[name] = Slave(scenario.instances[name])
        master = FixedStepMaster(scenario, slaves, order)
        master.initialize()
        # Nothing is written before the FMUs are up: bad input leaves the folder untouched.
        writer = TableWriter(out_dir, columns, scenario.record_format) if write else None
    except BaseException:
        _free(slaves)
        raise
    setup_time = _time.perf_counter() - wall_start
    bar = ProgressBar(scenario.name, scenario.start_time, scenario.stop_time, progress)
    error: BaseException | None = None
    loop_start = _time.perf_counter()
    try:
        master.run(table, lambda filled: writer.write(table, filled) if writer else None, bar)
    except BaseException as exc:  # FMU failure, divergence, Ctrl-C: keep what was recorded
        error = exc
    finally:
        rows = master.rows
        if writer is not None:  # every recorded row reaches the file, complete run or not
            writer.write(table, rows)
            writer.close()
        loop_time = _time.perf_counter() - loop_start
        bar.close()
        fmu_warnings = {name: slave.warnings for name, slave in slaves.items()}
        _free(slaves)

    time_col = table[:rows, 0].copy()
    data = {name: table[:rows, i].copy() for i, name in enumerate(columns) if i}
    fmu_time = {name: port.fmu_time for name, port in master.ports.items()}
    writer_time = writer.write_time if writer is not None else 0.0
    fmu_total = sum(fmu_time.values())
    simulated = float(time_col[-1] - scenario.start_time) if rows else 0.0
    summary["run"] = {
        "wall_time_s": None, "setup_time_s": setup_time, "loop_time_s": loop_time,
        "simulated_time_s": simulated,
        "real_time_factor": simulated / loop_time if loop_time > 0 else None,
        "fmu_time_s": fmu_time, "fmu_time_total_s": fmu_total,
        "master_time_s": loop_time - fmu_total,
        "master_overhead_fraction": (loop_time - fmu_total) / loop_time if loop_time else None,
        "writer_time_s": writer_time,
        "writer_process_time_s": writer.format_time if writer is not None else 0.0,
        "master_overhead_excluding_writer_fraction":
            (loop_time - fmu_total - writer_time) / loop_time if loop_time else None,
        "steps": {name: port.calls for name, port in master.ports.items()},
        "rows": rows, "fmu_warnings": fmu_warnings, "applied_events": master.applied_events,
    }
    result = RunResult(time_col, data, error is None, summary, out_dir if write else None)

    if error is not None:
        message = str(error) if isinstance(error, UserError) else \
            f"{type(error).__name__}: {error}"
        summary["status"] = "incomplete"
        summary["error"] = " ".join(message.split())
        summary["run"]["wall_time_s"] = _time.perf_counter() - wall_start
        if writer is not None:
            result.files = [writer.partial_path.name, "summary.partial.json"]
            write_summary(out_dir / "summary.partial.json", summary)
        if isinstance(error, SimulationError):
            where = f"; partial results in {writer.partial_path}" if writer is not None else ""
            exc = SimulationError(f"{error}{where}")
            exc.result = result
            raise exc from None
        raise error

    summary["status"] = "complete"
    metrics, reason = _metrics(scenario, time_col, data) if rows > 1 else (None, "no rows")
    summary["metrics"] = metrics
    if metrics is None:
        summary["metrics_skipped"] = reason
    if writer is not None:
        result.files.append(writer.finish().name)
        want_plots = scenario.plots if plots is None else plots
        if want_plots:
            trajectory = reference_trajectory(scenario, scenario.metrics.get("mpc", "mpc"))
            result.files += plot_results(out_dir, time_col, data, trajectory,
                                         **{r: scenario.metrics.get(r, r)
                                            for r in ("plant", "mpc", "hinf")})
        (out_dir / "summary.partial.json").unlink(missing_ok=True)
        for stale in ("results.csv.partial", "results.parquet.partial"):
            if stale != writer.partial_path.name:
                (out_dir / stale).unlink(missing_ok=True)
    summary["run"]["wall_time_s"] = _time.perf_counter() - wall_start
    if writer is not None:
        summary["files"] = result.files + ["summary.json"]
        write_summary(out_dir / "summary.json", summary)
        result.files.append("summary.json")
    return result


def _free(slaves: dict[str, Slave]) -> None:
    for slave in slaves.values():
        try:
            slave.free()
        except Exception:  # freeing a failed FMU must not hide the original error
            pass
    slaves.clear()


__all__ = ["RunResult", "reference_trajectory", "run"]
