"""Files that commands leave behind: written atomically, and their places checked first."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

from .errors import UserError


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename.

    The temporary file is in the same folder (created if missing), flushed to disk before
    the rename and removed if anything fails, so ``path`` holds either its old content or
    all of ``data``; the new file gets the permissions of an ordinary new file (0666 less
    the umask).

    Parameters
    ----------
    path : Path
        Destination file.
    data : bytes
        The whole new content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        # mkstemp creates the file 0600; give it the permissions of an ordinary new file
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` as UTF-8, atomically (:func:`write_bytes_atomic`).

    Parameters
    ----------
    path : Path
        Destination file.
    text : str
        The whole new content.
    """
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: Path, obj) -> None:
    """Write ``obj`` to ``path`` as JSON indented by 2, with a final newline, atomically.

    Parameters
    ----------
    path : Path
        Destination file.
    obj : JSON-serialisable object
        The data; NaN and infinities are written as ``NaN`` and ``Infinity`` (Python's
        JSON extension, which ``json.loads`` reads back).
    """
    write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=True) + "\n")


def json_ready(value):
    """``value`` for any JSON reader: NaN and infinities become None, numpy scalars Python
    numbers, tuples lists (in dicts and lists, at any depth).

    Parameters
    ----------
    value : object
        JSON-serialisable apart from those.
    """
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if type(value).__module__ == "numpy":  # numpy is loaded if there is one of its values
        import numpy

        if isinstance(value, numpy.generic):
            value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _writable_parent(path: Path, option: str) -> None:
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{option} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path}: cannot create it, {parent} is not writable")


def check_output_folder(out_dir: Path, option: str = "--out") -> None:
    """Raise a UserError now if ``out_dir`` cannot become the run's folder (nothing is written).

    Parameters
    ----------
    out_dir : Path
        It must be a folder or not exist yet, below a folder this process can write into.
    option : str
        The command-line option that named it, for the message.
    """
    out_dir = Path(out_dir)
    if out_dir.exists():
        if not out_dir.is_dir():
            raise UserError(f"{option} {out_dir}: exists and is not a folder")
        if not os.access(out_dir, os.W_OK | os.X_OK):
            raise UserError(f"{option} {out_dir}: the folder is not writable")
        return
    _writable_parent(out_dir, option)


def check_output_file(path: Path, option: str) -> None:
    """Raise a UserError now if ``path`` cannot be written later (nothing is written).

    Parameters
    ----------
    path : Path
        It must be a file or not exist yet, below a folder this process can write into.
    option : str
        The command-line option that named it, for the message.
    """
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder; expected a file name")
    if path.exists():
        if not os.access(path, os.W_OK) or not os.access(path.parent, os.W_OK | os.X_OK):
            raise UserError(f"{option} {path}: cannot replace it (not writable)")
        return
    _writable_parent(path, option)
