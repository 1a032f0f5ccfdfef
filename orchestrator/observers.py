"""Observers: what is watched during a run (libcosim's observers).

An :class:`Observer` has four hooks, all optional (the execution calls only the ones a
subclass overrides, so an unused hook costs nothing per step):

``started(execution)``
    once, after the instances are initialised;
``step_complete(k, t, bus)``
    after every macro step at t_k, with the bus (the algorithm's signals; read only). An
    observer that has it makes the execution take every step in Python (a few µs each, the
    paper's 40 000 steps); prefer the hooks below, which leave the steps in compiled code;
``advanced(k, t)``
    after the run has advanced to t_k (k steps taken): after each step, or each run of
    compiled steps (at least every :data:`~.execution.BLOCK_ROWS` steps) — progress;
``not_finite(k, t, bus)``
    after the first step at t_k whose bus holds a NaN or an infinity (the execution checks
    every step); raise to stop the run;
``recorded(rows)``
    with each block of recorded rows (``time`` then the recorded columns, the order of
    ``execution.columns``; a view valid only during the call: copy what you keep);
``finished(execution, complete)``
    once, when the run ends (``complete`` False after a failure or an interruption);

plus ``contribute(summary)`` to add entries to ``summary.json``. Recording streams: no
observer here keeps the whole table, so memory does not grow with the run's length.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from quadcosim.errors import SimulationError

from .tables import TableWriter

if TYPE_CHECKING:  # pragma: no cover
    from .execution import Execution


class Observer:
    """Base of the observers: no-op hooks a subclass overrides (see the module docstring)."""

    def started(self, execution: Execution) -> None:
        """Called once before the first step."""

    def step_complete(self, k: int, t: float, bus: np.ndarray) -> None:
        """Called after the macro step at t_k (and once at the stop time, k = n)."""

    def advanced(self, k: int, t: float) -> None:
        """Called when the run has reached t_k (s), after one step or a run of steps."""

    def not_finite(self, k: int, t: float, bus: np.ndarray) -> None:
        """Called after a step at t_k (s) whose bus holds a NaN or an infinity."""

    def recorded(self, rows: np.ndarray) -> None:
        """Called with each block of recorded rows."""

    def finished(self, execution: Execution, complete: bool) -> None:
        """Called once at the end of the run."""

    def contribute(self, summary: dict) -> None:
        """Add this observer's results to the run's summary."""


class TableRecorder(Observer):
    """Writes the recorded rows to ``results.csv`` / ``results.parquet`` as they come.

    The table stays under its ``.partial`` name until :meth:`commit`, which the execution
    calls just before it writes ``summary.json``: the complete table and its summary replace
    an earlier run's together (microseconds apart), not a whole figure-drawing apart.

    Parameters
    ----------
    out_dir : Path
        Output folder (exists).
    fmt : str
        ``csv`` or ``parquet``.
    """

    def __init__(self, out_dir: Path, fmt: str = "csv"):
        self.out_dir, self.fmt = Path(out_dir), fmt
        self.writer: TableWriter | None = None
        self.path: Path | None = None

    def started(self, execution: Execution) -> None:
        self.writer = TableWriter(self.out_dir, execution.columns, self.fmt)
        self.path = self.writer.partial_path

    def recorded(self, rows: np.ndarray) -> None:
        self.writer.write(rows)

    def finished(self, execution: Execution, complete: bool) -> None:
        if self.writer is None:
            return
        self.writer.close()
        self.path = self.writer.final_path if complete else self.writer.partial_path

    def commit(self) -> None:
        """Rename the complete table to its final name (after :meth:`finished`)."""
        if self.writer is not None and self.path == self.writer.final_path:
            self.writer.finish()

    def contribute(self, summary: dict) -> None:
        if self.writer is not None:
            summary["run"]["writer_time_s"] = self.writer.write_time
            summary.setdefault("files", []).append(self.path.name)


class Decimator(Observer):
    """Every ``every``-th recorded row of some columns: bounded copies for plots and campaigns.

    Parameters
    ----------
    columns : sequence of str, optional
        Column names to keep (default all); ``time`` is always kept.
    max_points : int, optional
        Keep at most this many rows (``every`` is chosen from the run's row count).
    every : int, optional
        Keep every ``every``-th row (rows 0, every, 2·every, …) instead.
    """

    def __init__(self, columns=None, max_points: int | None = None, every: int | None = None):
        if (max_points is None) == (every is None):
            raise ValueError("give exactly one of max_points and every")
        self.wanted, self.max_points, self.every = columns, max_points, every
        self._blocks: list[np.ndarray] = []
        self._seen = 0
        self.time = np.zeros(0)
        self.columns: dict[str, np.ndarray] = {}

    def started(self, execution: Execution) -> None:
        names = execution.columns
        wanted = names[1:] if self.wanted is None else [c for c in self.wanted if c in names]
        self._names = ["time", *wanted]
        self._index = np.array([names.index(c) for c in self._names], dtype=np.intp)
        if self.max_points is not None:
            self.every = max(1, math.ceil(execution.n_rows / self.max_points))

    def recorded(self, rows: np.ndarray) -> None:
        first = (-self._seen) % self.every
        if first < rows.shape[0]:
            self._blocks.append(rows[first::self.every][:, self._index])
        self._seen += rows.shape[0]

    def finished(self, execution: Execution, complete: bool) -> None:
        table = np.concatenate(self._blocks) if self._blocks else \
            np.zeros((0, len(self._names)))
        self._blocks = []
        self.time = table[:, 0].copy()
        self.columns = {name: table[:, i].copy() for i, name in enumerate(self._names) if i}


class TableCollector(Decimator):
    """Keeps every recorded row of every column in memory (tests and short runs; memory grows
    with the run).

    Attributes
    ----------
    time : ndarray
        Recorded instants (s), after the run.
    columns : dict of str to ndarray
        ``instance.variable`` → values.
    """

    def __init__(self):
        super().__init__(every=1)


class NonFiniteGuard(Observer):
    """Stops the run at the first step whose bus holds a NaN or an infinity.

    The error names the simulated time and the instance (and variable) that produced it.
    """

    def started(self, execution: Execution) -> None:
        bus = execution.algorithm.bus
        self._names = list(bus.index)  # (instance, variable) of each slot: index is in slot order
        self._origin = execution.scenario.origin

    def not_finite(self, k: int, t: float, bus: np.ndarray) -> None:
        slot = int(np.argmax(~np.isfinite(bus)))
        instance, variable = self._names[slot]
        raise SimulationError(f"{self._origin}: the co-simulation diverged: {instance}.{variable}"
                              f" = {bus[slot]} at t = {t:.6g} s", instance=instance, time=t)


class ProgressBar(Observer):
    """A tqdm bar over simulated time with the ETA (≈ 500 updates a run, at most 10 a second).

    Parameters
    ----------
    file : file object, optional
        Where the bar is drawn (default stderr).
    """

    def __init__(self, file=None):
        self.file = file
        self.bar = None

    def started(self, execution: Execution) -> None:
        from tqdm import tqdm

        sc = execution.scenario
        self._every = max(1, sc.n_steps // 500)
        self._next = self._every
        self._done = sc.start_time
        self.bar = tqdm(total=sc.stop_time - sc.start_time, desc=sc.name, unit="s sim",
                        leave=False, mininterval=0.1, smoothing=0.05, file=self.file,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| t = {n:.2f}/"
                                   "{total:.2f} s [{elapsed}<{remaining}, {rate_fmt}]")

    def advanced(self, k: int, t: float) -> None:
        if self.bar is not None and k >= self._next:
            self.bar.update(t - self._done)
            self._done, self._next = t, k + self._every

    def finished(self, execution: Execution, complete: bool) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


__all__ = ["Decimator", "NonFiniteGuard", "Observer", "ProgressBar", "TableCollector",
           "TableRecorder"]
