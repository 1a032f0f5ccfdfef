"""A campaign's files: the table of samples and the trajectories, append-only and readable.

The table (``samples.csv``) is append-only while the campaign runs: each row is one
``write`` followed by ``fsync``, so an interrupted campaign leaves every finished row; a row
torn by a crash mid-write is dropped when the table is read again. The trajectories
(``trajectories.jsonl``) are one JSON object per sample and line.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

from quadcosim.errors import UserError
from quadcosim.fileio import write_text_atomic

TABLE_NAME = "samples.csv"
TRAJECTORIES_NAME = "trajectories.jsonl"
FIXED_COLUMNS = ("sample", "key", "seed", "status", "reason", "wall_time_s", "worker")


def _format(value) -> str:
    if isinstance(value, float):
        return repr(value)  # exact round trip
    return "" if value is None else str(value)


def csv_line(columns: list[str], row: dict) -> str:
    """One CSV line (with its newline) of ``row``'s values in the order of ``columns``.

    Floats are written by ``repr`` (they read back to the same binary value), a missing
    value or None as an empty field.

    Parameters
    ----------
    columns : list of str
        Column names.
    row : dict
        Column name → value.
    """
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([_format(row.get(c)) for c in columns])
    return buffer.getvalue()


def write_table(path: Path, columns: list[str], rows: list[dict]) -> None:
    """Write a whole ``samples.csv`` atomically: the header, then one line per row.

    Parameters
    ----------
    path : Path
        ``samples.csv``.
    columns : list of str
        Column names, in order.
    rows : list of dict
        Column name → value, in the order they are written.
    """
    write_text_atomic(path, "".join([csv_line(columns, dict(zip(columns, columns))),
                                     *(csv_line(columns, row) for row in rows)]))


def _parse(value: str, column: str):
    if column in ("sample", "seed"):
        return int(value)
    if column in ("key", "status", "reason", "worker"):
        return value
    return float(value) if value != "" else None  # a metric the run did not cover


def read_samples(path: Path) -> tuple[list[str], list[dict]]:
    """Columns and rows of a campaign table; a torn last row (no newline) is dropped.

    Parameters
    ----------
    path : Path
        ``samples.csv``.

    Raises
    ------
    UserError
        A file that is not a campaign table (unreadable, no ``sample``/``key``/``status``
        columns, or a row whose values do not parse), naming the line.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the campaign table ({exc})") from None
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    try:
        columns = next(reader)
    except StopIteration:
        return [], []
    except csv.Error as exc:
        raise UserError(f"{path}:1: not a campaign table ({exc})") from None
    missing = [c for c in FIXED_COLUMNS if c not in columns]
    if missing:
        raise UserError(f"{path}:1: not a campaign table (no column {missing[0]!r}; expected "
                        f"{', '.join(FIXED_COLUMNS)} first); use another --out or --force")
    rows = []
    try:
        for line, fields in enumerate(reader, 2):
            if len(fields) != len(columns):
                raise UserError(f"{path}:{line}: {len(fields)} values, expected "
                                f"{len(columns)}; the table is not this campaign's or was "
                                f"edited (use another --out or --force)")
            try:
                rows.append({c: _parse(v, c) for c, v in zip(columns, fields)})
            except ValueError as exc:
                raise UserError(f"{path}:{line}: not a campaign row ({exc}); use another "
                                f"--out or --force") from None
    except csv.Error as exc:
        raise UserError(f"{path}: not a campaign table ({exc})") from None
    return columns, rows


class TableAppender:
    """Appends rows to the CSV table; each row is one write, flushed and fsynced.

    A missing table is created with the header line (atomically); an existing one is
    appended to after cutting a torn last line. The file stays open until :meth:`close`.

    Parameters
    ----------
    path : Path
        ``samples.csv``.
    columns : list of str
        Column names, in order; an existing table is assumed to have them.
    """

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = Path(path), columns
        if not self.path.is_file():
            write_table(self.path, columns, [])
        else:
            self._repair()
        self.file = open(self.path, "a", encoding="utf-8")  # kept open: one row per write

    def _repair(self) -> None:
        """Cut a torn last line so that the next row starts on a line of its own."""
        with open(self.path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)

    def append(self, row: dict) -> None:
        """Write one row (:func:`csv_line`) and fsync it before returning.

        Parameters
        ----------
        row : dict
            Column name → value; missing columns are empty.
        """
        self.file.write(csv_line(self.columns, row))
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        """Close the table file."""
        self.file.close()


def append_jsonl(path: Path, obj: dict) -> None:
    """Append ``obj`` as one JSON line to ``path`` (created if missing), fsynced.

    Parameters
    ----------
    path : Path
        ``trajectories.jsonl``.
    obj : dict
        JSON-serialisable; NaN is written as ``NaN``.
    """
    line = json.dumps(obj, allow_nan=True) + "\n"
    with open(path, "a", encoding="utf-8") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def read_trajectories(path: Path) -> dict[str, dict]:
    """Sample key → decimated trajectory (last entry wins; a torn or foreign line is skipped).

    Parameters
    ----------
    path : Path
        ``trajectories.jsonl``.
    """
    out: dict[str, dict] = {}
    if not Path(path).is_file():
        return out
    for line in Path(path).read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(entry, dict) and isinstance(entry.get("key"), str):
            out[entry["key"]] = entry
    return out


# --------------------------------------------------------------------------- the cluster

