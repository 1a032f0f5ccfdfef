"""Observers: what is recorded and shown — results table, summary, progress bar, plots.

The table is written incrementally to ``results.csv.partial`` (or ``.parquet.partial``) while
the run goes on, each block flushed to disk, and renamed to ``results.csv`` only when the run
completes. A run that fails keeps the readable partial table and writes
``summary.partial.json`` with ``"status": "incomplete"``; the files of a previous complete
run in the same folder are left as they were.
"""

from __future__ import annotations

import io
import math
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from quadcosim.fileio import write_bytes_atomic, write_json_atomic


class TableWriter:
    """Append-only results table, complete only after :meth:`finish`.

    CSV rows are formatted in a forked writer process (where ``fork`` exists), which takes
    the text formatting — about 15 µs a row — off the master's loop and onto another core;
    the master only sends each block's raw bytes. If the master dies, the writer still gets
    end-of-file on its pipe, writes what it has received and closes the file.

    Parameters
    ----------
    out_dir : Path
        Output folder (created).
    columns : list of str
        Column names, ``time`` first.
    fmt : str
        ``csv`` or ``parquet`` (needs pyarrow).
    """

    def __init__(self, out_dir: Path, columns: list[str], fmt: str = "csv"):
        self.columns, self.fmt = columns, fmt
        self.final_path = Path(out_dir) / f"results.{fmt}"
        self.partial_path = self.final_path.with_name(self.final_path.name + ".partial")
        self.rows_written = 0
        self.write_time = 0.0  # spent by the master
        self.format_time = 0.0  # spent by the writer process
        self._parquet = self._process = None
        self._closed = False
        out_dir.mkdir(parents=True, exist_ok=True)
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            self._pa = pa
            self._schema = pa.schema([(c, pa.float64()) for c in columns])
            self._parquet = pq.ParquetWriter(str(self.partial_path), self._schema)
            return
        with open(self.partial_path, "w", encoding="utf-8", newline="\n") as f:
            f.write(",".join(columns) + "\n")
        if "fork" in multiprocessing.get_all_start_methods():
            context = multiprocessing.get_context("fork")
            self._pipe, child_end = context.Pipe()
            self._process = context.Process(target=_csv_writer_process, daemon=True,
                                            args=(child_end, str(self.partial_path),
                                                  len(columns)))
            self._process.start()
            child_end.close()
        else:
            self._file = open(self.partial_path, "a", encoding="utf-8", newline="\n")

    def write(self, table: np.ndarray, rows: int) -> None:
        """Append ``table[rows_written:rows]`` (pushed to disk block by block)."""
        if rows <= self.rows_written:
            return
        start = time.perf_counter()
        block = table[self.rows_written:rows]
        if self._parquet is not None:
            arrays = [self._pa.array(block[:, i]) for i in range(block.shape[1])]
            self._parquet.write_table(self._pa.Table.from_arrays(arrays, schema=self._schema))
        elif self._process is not None:
            self._pipe.send_bytes(np.ascontiguousarray(block).tobytes())
        else:
            self._file.write(format_csv_rows(block))
            self._file.flush()
        self.rows_written = rows
        self.write_time += time.perf_counter() - start

    def close(self) -> None:
        """Flush and close the partial table (it stays readable under its partial name)."""
        if self._closed:
            return
        self._closed = True
        if self._parquet is not None:
            self._parquet.close()
        elif self._process is not None:
            start = time.perf_counter()
            self._pipe.send_bytes(b"")  # end of table
            status, value = self._pipe.recv()
            self._process.join()
            self._pipe.close()
            self.write_time += time.perf_counter() - start
            if status != "closed":
                raise OSError(f"{self.partial_path}: the table writer failed: {value}")
            self.format_time = value
        else:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def finish(self) -> Path:
        """Close and rename the partial table to its final name (atomic)."""
        self.close()
        os.replace(self.partial_path, self.final_path)
        return self.final_path


def format_csv_rows(block: np.ndarray) -> str:
    """CSV lines of ``block``; floats in their shortest exact (round-trip) form."""
    return "".join(",".join(map(repr, row)) + "\n" for row in block.tolist())


def _csv_writer_process(pipe, path: str, n_columns: int) -> None:
    """Writer process: append the blocks received on ``pipe`` until an empty one or EOF."""
    busy = 0.0
    try:
        with open(path, "a", encoding="utf-8", newline="\n") as f:
            while True:
                try:
                    data = pipe.recv_bytes()
                except EOFError:  # the master died: keep what was received
                    break
                if not data:
                    break
                start = time.perf_counter()
                f.write(format_csv_rows(np.frombuffer(data).reshape(-1, n_columns)))
                f.flush()
                busy += time.perf_counter() - start
            f.flush()
            os.fsync(f.fileno())
        pipe.send(("closed", busy))
    except BaseException as exc:  # reported to the master, which raises it
        try:
            pipe.send(("failed", f"{type(exc).__name__}: {exc}"))
        except OSError:
            pass


def read_table(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a results table (CSV or Parquet, complete or partial): time and columns."""
    path = Path(path)
    if ".parquet" in path.name:
        import pyarrow.parquet as pq

        data = pq.read_table(str(path))
        columns = {name: data.column(name).to_numpy() for name in data.column_names}
    else:
        with open(path, encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            values = np.loadtxt(f, delimiter=",", ndmin=2)
        if values.size == 0:
            values = np.zeros((0, len(header)))
        columns = {name: values[:, i] for i, name in enumerate(header)}
    return columns.pop("time"), columns


class ProgressBar:
    """A tqdm bar over simulated time (s) with the ETA; silent when ``enabled`` is False."""

    def __init__(self, name: str, start: float, stop: float, enabled: bool = True):
        self.bar = None
        self.start = start
        self.done = start
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=stop - start, desc=name, unit="s sim", leave=False,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| t = {n:.2f}/"
                                       "{total:.2f} s [{elapsed}<{remaining}, {rate_fmt}]")

    def __call__(self, t: float) -> None:
        if self.bar is not None:
            self.bar.update(t - self.done)
            self.done = t

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def write_summary(path: Path, summary: dict) -> None:
    """summary.json (atomic); NaN metrics become null so that any JSON reader accepts it."""

    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return clean(value.item())
        return value

    write_json_atomic(path, clean(summary))


# --------------------------------------------------------------------------- plots

def save_figure(fig, path: Path) -> str:
    """Write ``fig`` atomically to ``path`` as PNG, close it, and return the file name."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    write_bytes_atomic(path, buffer.getvalue())
    plt.close(fig)
    return Path(path).name


def plot_results(out_dir: Path, time: np.ndarray, columns: dict[str, np.ndarray],
                 trajectory=None, plant: str = "plant", mpc: str = "mpc",
                 hinf: str = "hinf") -> list[str]:
    """The paper's Figs. 2–4 plus control inputs and disturbances, as PNG files.

    Parameters
    ----------
    out_dir : Path
        Folder of the PNG files.
    time, columns : arrays
        The results table (s; ``instance.variable`` columns).
    trajectory : Trajectory, optional
        The reference, evaluated at ``time`` for the reference curves; without it the
        E-SSPC's held references ``mpc.x_ref`` … are drawn.
    plant, mpc, hinf : str
        Instance names.

    Returns
    -------
    list of str
        Names of the files written (a figure whose columns are missing is skipped).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def col(instance: str, name: str):
        return columns.get(f"{instance}.{name}")

    written: list[str] = []
    position = [col(plant, a) for a in "xyz"]
    if any(p is None for p in position):
        return written
    if trajectory is not None:
        ref = np.array([trajectory.evaluate(float(t)).position for t in time])
        reference = [ref[:, i] for i in range(3)]
        ref_label = "reference"
    else:
        reference = [col(mpc, f"{a}_ref") for a in "xyz"]
        ref_label = "E-SSPC reference (held)"

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if reference[0] is not None:
        ax.plot(*reference, "--", color="tab:red", lw=1.2, label=ref_label)
    ax.plot(*position, color="tab:blue", lw=1.0, label="quadrotor")
    ax.scatter(*(p[:1] for p in position), color="k", s=12, label="start")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("Path in 3-D (paper Fig. 2)")
    ax.legend(loc="upper left")
    written.append(save_figure(fig, out_dir / "fig2_path_3d.png"))

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, axis, actual, ref in zip(axes, "xyz", position, reference):
        if ref is not None:
            ax.plot(time, ref, "--", color="tab:red", lw=1.2, label=ref_label)
        ax.plot(time, actual, color="tab:blue", lw=1.0, label=axis)
        ax.set_ylabel(f"{axis} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("Positions and references (paper Fig. 3)")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    written.append(save_figure(fig, out_dir / "fig3_positions.png"))

    angles = [col(plant, a) for a in ("phi", "theta", "psi")]
    if all(a is not None for a in angles):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for ax, name, actual in zip(axes, ("phi", "theta", "psi"), angles):
            filtered, held = col(hinf, f"{name}_d"), col(mpc, f"{name}_ref")
            if held is not None:
                ax.plot(time, held, color="tab:gray", lw=0.8, label=f"{name}_ref (E-SSPC, held)")
            if filtered is not None:
                ax.plot(time, filtered, "--", color="tab:red", lw=1.2,
                        label=f"{name}_d (H-inf filtered)")
            ax.plot(time, actual, color="tab:blue", lw=1.0, label=name)
            ax.set_ylabel(f"{name} (rad)")
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=7)
        axes[0].set_title("Attitudes and references (paper Fig. 4)")
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        written.append(save_figure(fig, out_dir / "fig4_attitudes.png"))

    thrust = col(mpc, "U1")
    torques = {name: col(hinf, name) for name in ("tau_phi", "tau_theta", "tau_psi")}
    disturbances = {name: col(plant, name) for name in
                    ("dist_tau_phi", "dist_tau_theta", "dist_tau_psi", "dist_fx", "dist_fy",
                     "dist_fz")}
    if thrust is not None or any(v is not None for v in torques.values()):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        if thrust is not None:
            axes[0].plot(time, thrust, color="tab:blue", lw=1.0)
        axes[0].set_ylabel("U1 (N)")
        axes[0].set_title("Control inputs and disturbances")
        for name, values in torques.items():
            if values is not None:
                axes[1].plot(time, values, lw=1.0, label=name)
        axes[1].set_ylabel("torque (N·m)")
        axes[1].legend(loc="best", fontsize=8)
        for name, values in disturbances.items():
            if values is not None and np.any(values):
                unit = "N" if name.startswith("dist_f") else "N·m"
                axes[2].step(time, values, where="post", lw=1.2, label=f"{name} ({unit})")
        axes[2].set_ylabel("disturbance")
        axes[2].legend(loc="best", fontsize=8)
        axes[-1].set_xlabel("time (s)")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        written.append(save_figure(fig, out_dir / "fig5_inputs_disturbances.png"))
    return written


__all__ = ["ProgressBar", "TableWriter", "plot_results", "read_table", "write_summary"]
