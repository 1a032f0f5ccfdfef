"""Results tables: CSV with exact shortest floats, Parquet in compressed row groups; reading.

CSV floats are written in their shortest exact form — the text Python's ``repr`` gives, so
``float(text)`` returns the same float. :func:`format_csv_rows` produces exactly that text
much faster than ``repr``: orjson formats the block (shortest round-trip digits, like
``repr``), and one pass in C (``_speedups.c``) turns its JSON into CSV lines and rewrites the
only two forms in which orjson and ``repr`` differ to ``repr``'s (``1e-7`` → ``1e-07``;
``0.0000123`` → ``1.23e-05``). A row with a non-finite value (which orjson cannot write) is
formatted with ``repr``. A test checks the equality on 1.6 million floats of every magnitude.

Parquet files are written in row groups of :data:`PARQUET_ROW_GROUP` rows, each column
byte-stream-split and compressed with zstd (no dictionary): for the paper's table 6 times
smaller than the CSV (≈ 410 MB against 2.45 GB per simulated hour) and written 20 times
faster than the CSV is formatted — the format for long runs (``docs/scenarios.md``). Every
Parquet reader of format 2.8 or newer reads it (pyarrow, pandas, polars, DuckDB, Spark).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

#: Rows per Parquet row group (≈ 5 MB of float64 for 40 columns held until it is written).
PARQUET_ROW_GROUP = 16384


def format_csv_rows(block: np.ndarray) -> bytes:
    """CSV lines (UTF-8) of a block of rows, each float as ``repr`` writes it.

    Parameters
    ----------
    block : 2-D array of float64
        The rows.
    """
    import orjson

    from ._speedups import csv_from_json

    block = np.ascontiguousarray(block, dtype=np.float64)
    if block.size == 0:
        return b""
    finite = np.isfinite(block).all(axis=1)
    if not finite.all():  # orjson writes null for NaN and inf: such rows go through repr
        return b"".join(format_csv_rows(block[i:i + 1]) if finite[i] else
                        (",".join(map(repr, block[i].tolist())) + "\n").encode()
                        for i in range(block.shape[0]))
    return csv_from_json(orjson.dumps(block, option=orjson.OPT_SERIALIZE_NUMPY))


class TableWriter:
    """Append-only results table, complete only after :meth:`finish`.

    The table is written to ``results.<fmt>.partial`` block by block as the run goes on (CSV
    blocks are flushed to the file at once, so a partial CSV is readable at any time; a
    partial Parquet file is readable once closed) and renamed to ``results.<fmt>`` by
    :meth:`finish`.

    Parameters
    ----------
    out_dir : Path
        Output folder (must exist).
    columns : sequence of str
        Column names, ``time`` first.
    fmt : str
        ``csv`` or ``parquet``.
    """

    def __init__(self, out_dir: Path, columns, fmt: str = "csv"):
        self.columns, self.fmt = list(columns), fmt
        self.final_path = Path(out_dir) / f"results.{fmt}"
        self.partial_path = self.final_path.with_name(self.final_path.name + ".partial")
        self.rows_written = 0
        self.write_time = 0.0
        self._closed = False
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            self._pa = pa
            self._schema = pa.schema([(c, pa.float64()) for c in self.columns])
            self._parquet = pq.ParquetWriter(str(self.partial_path), self._schema,
                                             compression="zstd", use_dictionary=False,
                                             use_byte_stream_split=True)
            self._pending: list[np.ndarray] = []
            self._pending_rows = 0
        else:
            self._file = open(self.partial_path, "wb")
            self._file.write((",".join(self.columns) + "\n").encode())
            self._file.flush()

    def write(self, block: np.ndarray) -> None:
        """Append the rows of ``block`` (time first, then the recorded columns)."""
        start = time.perf_counter()
        if self.fmt == "parquet":
            self._pending.append(block.copy())
            self._pending_rows += block.shape[0]
            if self._pending_rows >= PARQUET_ROW_GROUP:
                self._write_row_group()
        else:
            self._file.write(format_csv_rows(block))
            self._file.flush()
        self.rows_written += block.shape[0]
        self.write_time += time.perf_counter() - start

    def _write_row_group(self) -> None:
        if not self._pending_rows:
            return
        data = np.concatenate(self._pending)
        self._pending, self._pending_rows = [], 0
        arrays = [self._pa.array(data[:, i]) for i in range(data.shape[1])]
        self._parquet.write_table(self._pa.Table.from_arrays(arrays, schema=self._schema))

    def close(self) -> None:
        """Flush and close the partial table (it stays readable under its partial name)."""
        if self._closed:
            return
        self._closed = True
        start = time.perf_counter()
        if self.fmt == "parquet":
            self._write_row_group()
            self._parquet.close()
        else:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
        self.write_time += time.perf_counter() - start

    def finish(self) -> Path:
        """Close and rename the partial table to its final name (atomic)."""
        self.close()
        os.replace(self.partial_path, self.final_path)
        return self.final_path


def read_table(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a results table (CSV or Parquet, complete or partial): time and columns.

    Parameters
    ----------
    path : Path
        ``results.csv``, ``results.parquet`` or their ``.partial`` forms.

    Notes
    -----
    A partial CSV whose last line was cut by a crash mid-write loses that line only.
    """
    path = Path(path)
    if ".parquet" in path.name:
        import pyarrow.parquet as pq

        data = pq.read_table(str(path))
        columns = {name: data.column(name).to_numpy() for name in data.column_names}
    else:
        with open(path, encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            # every complete line ends in a newline; a last line without one was cut
            complete = f.read().split("\n")[:-1]
        values = np.loadtxt(complete, delimiter=",", ndmin=2) if complete else \
            np.zeros((0, len(header)))
        columns = {name: values[:, i] for i, name in enumerate(header)}
    return columns.pop("time"), columns


__all__ = ["PARQUET_ROW_GROUP", "TableWriter", "format_csv_rows", "read_table"]
