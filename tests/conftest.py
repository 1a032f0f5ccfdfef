"""Fixtures shared by every test package: the project's FMUs, built once per session.

``project_fmus`` builds the three FMUs into ``build/fmus/`` (quadcosim.fmus.build.DEFAULT_OUT,
where ``quadcosim run`` finds them; the content hash makes a second build a no-op), so the
whole suite builds them at most once. ``simulate`` runs a scenario of the project the way
``quadcosim run`` loads it, in memory, with the table collected. ``project_modules`` lists
the project's modules as pyproject.toml installs them.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from quadcosim.fmus.build import DEFAULT_OUT, build_all

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"


@pytest.fixture(scope="session")
def project_fmus() -> dict[str, Path]:
    """FMU name → the project's .fmu file (built when missing or stale)."""
    return {name: Path(path) for name, path in build_all(DEFAULT_OUT).items()}


def project_modules() -> dict[str, Path]:
    """Dotted name → file of every module of the project's packages, from pyproject.toml's
    ``package-dir`` (a package added there is covered at once)."""
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    found = {}
    for package, folder in pyproject["tool"]["setuptools"]["package-dir"].items():
        for path in sorted((REPO / folder).glob("*.py")):
            found[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return found


def simulate(scenario, overrides=(), algorithm=None, **options):
    """Load a scenario file as ``quadcosim run`` does and run it in memory (table collected)."""
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    options.setdefault("write", False)
    options.setdefault("collect", True)
    return run(load(scenario, overrides, algorithm), **options)
