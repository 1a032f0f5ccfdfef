"""Fixtures shared by every test package: the project's FMUs, built once per session.

``project_fmus`` builds the three FMUs into ``build/fmus/`` (quadcosim.fmus.build.DEFAULT_OUT,
where ``quadcosim run`` finds them; the content hash makes a second build a no-op), so the
whole suite builds them at most once. ``simulate`` runs a scenario of the project the way
``quadcosim run`` loads it, in memory, with the table collected.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from quadcosim.fmus.build import DEFAULT_OUT, build_all

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"


@pytest.fixture(scope="session")
def project_fmus() -> dict[str, Path]:
    """FMU name → the project's .fmu file (built when missing or stale)."""
    return {name: Path(path) for name, path in build_all(DEFAULT_OUT).items()}


def simulate(scenario, overrides=(), algorithm=None, **options):
    """Load a scenario file as ``quadcosim run`` does and run it in memory (table collected)."""
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    options.setdefault("write", False)
    options.setdefault("collect", True)
    return run(load(scenario, overrides, algorithm), **options)
