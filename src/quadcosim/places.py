"""Where quadcosim writes when nobody says where: one rule for each kind of file.

* **Results** (``quadcosim run``, ``report``, ``sweep``): ``results/`` of the working folder
  when it is a quadcosim project folder — the source checkout, or a folder made by
  ``quadcosim init`` (it has a ``scenarios/`` folder) — else the user's data folder,
  ``$XDG_DATA_HOME/quadcosim/results`` (by default ``~/.local/share/quadcosim/results``), so
  that a command run from any other folder leaves nothing behind there.
* **Built FMUs** and other build products (:func:`build_folder`): ``build/`` of the source
  checkout the package runs from (:data:`CHECKOUT`), else the user's cache,
  ``$XDG_CACHE_HOME/quadcosim`` (by default ``~/.cache/quadcosim``): the FMUs in its
  ``fmus/`` (``quadcosim.fmus.build.DEFAULT_OUT``), the native ones in ``fmus/native/``, the
  DAQP sources they compile in ``daqp/``.
* **Prebuilt native FMUs**: an installed wheel carries the native FMUs (FMI 2.0 and 3.0)
  compiled when the wheel was built, in the package (:data:`PREBUILT_NATIVE`,
  :func:`prebuilt_native`); ``--fmus native`` / ``native-fmi3`` run those outside a checkout
  and compile nothing. A checkout builds its own into ``build/fmus/native/``.

docs/scenarios.md documents them.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

#: Where a wheel carries the native FMUs prebuilt, relative to the ``quadcosim`` package:
#: ``fmi2/<FMU>.fmu`` and ``fmi3/<FMU>.fmu``, the layout of the checkout's
#: ``build/fmus/native/`` (setup.py puts them there when it builds the wheel).
PREBUILT_NATIVE = "fmus/native/prebuilt"


def _checkout() -> Path | None:
    root = Path(__file__).resolve().parents[2]  # src/quadcosim/places.py in a checkout
    return root if (root / "pyproject.toml").is_file() and (root / "models").is_dir() \
        else None


#: The source checkout this package runs from (an editable install: the folder with
#: ``pyproject.toml`` and ``models/``), or None for an installed wheel. A checkout compiles
#: the C parts of the FMUs from its sources; an installed package uses those its wheel was
#: built with (no C compiler needed).
CHECKOUT = _checkout()


def build_folder() -> Path:
    """Where build products go unless told otherwise (the module's rule): ``build/`` of the
    checkout (:data:`CHECKOUT`), else ``$XDG_CACHE_HOME/quadcosim`` (:func:`user_folder`)."""
    if CHECKOUT is not None:
        return CHECKOUT / "build"
    return user_folder("XDG_CACHE_HOME", ".cache")


def fmus_folder() -> Path:
    """Where the project's FMUs are built unless told otherwise: ``fmus/`` of
    :func:`build_folder` (``build/fmus/`` of a checkout); the native ones in its ``native/``.
    """
    return build_folder() / "fmus"


def prebuilt_native() -> Path | None:
    """The folder of the native FMUs this installed package carries prebuilt
    (:data:`PREBUILT_NATIVE`), or None: a checkout, or a package built without them."""
    folder = Path(__file__).resolve().parent / PREBUILT_NATIVE
    return folder if folder.is_dir() else None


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
