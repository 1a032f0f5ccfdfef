"""Fixtures shared by every test package: the project's FMUs, built once per session.

``project_fmus`` builds the three FMUs into ``build/fmus/`` (quadcosim.fmus.build.DEFAULT_OUT,
where ``quadcosim run`` finds them; the content hash makes a second build a no-op), so the
whole suite builds them at most once. ``simulate`` runs a scenario of the project the way
``quadcosim run`` loads it, in memory, with the table collected. ``project_modules`` lists
the project's modules as pyproject.toml installs them; ``copy_archive`` makes the altered
FMUs and SSP archives of the tests of bad input; ``assert_same_run`` compares two runs' tables
bit for bit.
"""

from __future__ import annotations

import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadcosim.fmus.build import DEFAULT_OUT, build_all

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"

#: The files that take minutes (kill campaigns, the wheel, the native builds), run first:
#: ``make test`` spreads the files over two xdist workers in this order
#: (``--dist loadfile --no-loadscope-reorder``), and a long file started last would run alone
#: at the end while the other worker idles.
LONG_FILES = ("reliability/test_faults.py", "core/test_installed.py",
              "reliability/test_generative.py", "fmus/test_native.py")


def pytest_collection_modifyitems(config, items) -> None:
    """:data:`LONG_FILES` first, in that order; the others keep theirs."""
    def rank(item) -> int:
        path = Path(str(item.path)).resolve().relative_to(REPO / "tests").as_posix()
        return LONG_FILES.index(path) if path in LONG_FILES else len(LONG_FILES)

    items.sort(key=rank)  # stable: within a rank, the collection order


@pytest.fixture(scope="session")
def project_fmus() -> dict[str, Path]:
    """FMU name → the project's .fmu file (built when missing or stale)."""
    return {name: Path(path) for name, path in build_all(DEFAULT_OUT).items()}


@pytest.fixture(scope="session")
def native_fmus() -> dict[tuple[str, str], Path]:
    """(FMU name, FMI version "2.0" or "3.0") → the project's native .fmu, built once per
    session into ``build/fmus/native/`` (cached by content hash, as ``quadcosim build`` does)."""
    from quadcosim.fmus.native import build as native_build

    return native_build.build_native(native_build.DEFAULT_OUT)


def project_modules() -> dict[str, Path]:
    """Dotted name → file of every module of the project's packages, from pyproject.toml's
    ``package-dir`` (a package added there is covered at once)."""
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    found = {}
    for package, folder in pyproject["tool"]["setuptools"]["package-dir"].items():
        for path in sorted((REPO / folder).glob("*.py")):
            found[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return found


def copy_archive(source: Path, target: Path, edit=None, drop=(), add=None) -> Path:
    """A copy of the zip archive ``source`` (an FMU, an SSP) with members altered.

    Parameters
    ----------
    source, target : Path
        The archive and its copy (written).
    edit : callable, optional
        ``edit(name, data) -> bytes``: the new content of each member.
    drop : collection of str
        Members left out: a name, or a folder's prefix ending in ``/``.
    add : dict of str to bytes, optional
        Members added at the end.
    """
    def dropped(name: str) -> bool:
        return any(name == d or (d.endswith("/") and name.startswith(d)) for d in drop)

    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w") as dst:
        for item in src.infolist():
            if dropped(item.filename):
                continue
            data = src.read(item.filename)
            dst.writestr(item, edit(item.filename, data) if edit else data)
        for name, data in (add or {}).items():
            dst.writestr(name, data)
    return target


def assert_same_run(a, b) -> None:
    """Two runs' tables (anything with ``time``, ``columns`` and ``[name]``) are the same bit
    for bit: the instants, the columns in the same order, every value's 64 bits (so -0.0 is
    not 0.0, and a NaN equals only the same NaN)."""
    def bits(values) -> np.ndarray:
        return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)

    assert list(a.columns) == list(b.columns)
    assert np.array_equal(bits(a.time), bits(b.time)), "time"
    for name in a.columns:
        assert np.array_equal(bits(a[name]), bits(b[name])), name


def simulate(scenario, overrides=(), algorithm=None, **options):
    """Load a scenario file as ``quadcosim run`` does and run it in memory (table collected)."""
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    options.setdefault("write", False)
    options.setdefault("collect", True)
    return run(load(scenario, overrides, algorithm), **options)
