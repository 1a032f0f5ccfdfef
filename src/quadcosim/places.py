"""Where quadcosim writes when nobody says where: one rule for each kind of file.

* **Results** (``quadcosim run``, ``report``, ``sweep``): ``results/`` of the working folder
  when it is a quadcosim project folder — the source checkout, or a folder made by
  ``quadcosim init`` (it has a ``scenarios/`` folder) — else the user's data folder,
  ``$XDG_DATA_HOME/quadcosim/results`` (by default ``~/.local/share/quadcosim/results``), so
  that a command run from any other folder leaves nothing behind there.
* **Built FMUs**: ``build/fmus/`` of the source checkout the package runs from, else the
  user's cache, ``$XDG_CACHE_HOME/quadcosim/fmus`` (by default ``~/.cache/quadcosim/fmus``)
  (``quadcosim.fmus.build.DEFAULT_OUT``).

docs/scenarios.md documents both.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path


def is_project_folder(folder: Path) -> bool:
    """Whether ``folder`` is a quadcosim project folder (see the module docstring).

    Parameters
    ----------
    folder : Path
        The folder to look at, usually the working folder.
    """
    if (folder / "scenarios").is_dir():
        return True
    try:
        data = tomllib.loads((folder / "pyproject.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return data.get("project", {}).get("name") == "quadcosim"


def user_folder(variable: str, default: str) -> Path:
    """``$variable/quadcosim``, or ``~/default/quadcosim`` when the variable is unset or not an
    absolute path (the XDG base directory rule).

    Parameters
    ----------
    variable : str
        ``XDG_DATA_HOME`` or ``XDG_CACHE_HOME``.
    default : str
        The folder under the home folder, e.g. ``.local/share``.
    """
    value = os.environ.get(variable, "")
    base = Path(value) if value and Path(value).is_absolute() else Path.home() / default
    return base / "quadcosim"


def results_root() -> Path:
    """The folder the commands' default output folders are made in (the module's rule)."""
    if is_project_folder(Path.cwd()):
        return Path("results")
    return user_folder("XDG_DATA_HOME", ".local/share") / "results"
