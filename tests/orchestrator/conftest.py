"""Fixtures of the orchestrator tests: tiny FMUs built once per session, scenario files.

The tiny FMUs (a sampled-data gain, an Euler integrator, an FMU that fails at a given time)
are real pythonfmu FMUs built from ``fmu_sources/`` in a subprocess, so that their modules
are not imported into the test process. They keep the master's own tests fast and exact.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

SOURCES = Path(__file__).with_name("fmu_sources")
REPO = Path(__file__).resolve().parents[2]

#: An integrator in a loop with a sampled-data gain: the master's tests' smallest scenario
#: (``{integrator}``, ``{gain}`` are replaced by the test FMUs' paths).
GAIN_LOOP = """
    stop_time = 1.0
    step = 0.01
    connections = ["int.x -> gain.u", "gain.y -> int.u"]
    [instances.int]
    fmu = "{integrator}"
    [instances.gain]
    fmu = "{gain}"
    sampled_data = true
    """


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict[str, Path]:
    """name → .fmu path: gain, integrator, failing, no_start, not_a_zip, no_description."""
    out = tmp_path_factory.mktemp("test_fmus")
    scripts = {"gain": "qctest_gain.py", "integrator": "qctest_integrator.py",
               "failing": "qctest_failing.py"}
    code = ("import sys\nfrom pythonfmu.builder import FmuBuilder\n"
            "for script in sys.argv[2:]:\n"
            "    print(FmuBuilder.build_FMU(script, dest=sys.argv[1]))\n")
    done = subprocess.run([sys.executable, "-c", code, str(out),
                           *(str(SOURCES / s) for s in scripts.values())],
                          capture_output=True, text=True, check=True, cwd=out)
    built = [Path(line) for line in done.stdout.split()]
    fmus = dict(zip(scripts, built))
    # An FMU whose input has no start value (not allowed by FMI 2.0, but found in the wild).
    fmus["no_start"] = out / "QcTestGainNoStart.fmu"
    with zipfile.ZipFile(fmus["gain"]) as src, zipfile.ZipFile(fmus["no_start"], "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                head, tail = text.split('name="u"', 1)
                tail = tail.replace('<Real start="0"/>', "<Real/>", 1)
                data = (head + 'name="u"' + tail).encode()
            dst.writestr(item, data)
    fmus["not_a_zip"] = out / "NotAZip.fmu"
    fmus["not_a_zip"].write_text("this is not an FMU\n")
    fmus["no_description"] = out / "NoDescription.fmu"
    with zipfile.ZipFile(fmus["no_description"], "w") as z:
        z.writestr("readme.txt", "a zip, but no modelDescription.xml")
    return fmus


@pytest.fixture
def write_scenario(tmp_path, test_fmus):
    """Write a scenario file; ``{gain}``-style placeholders become the test FMUs' paths."""

    def write(text: str, name: str = "scenario.toml") -> Path:
        body = textwrap.dedent(text)
        for key, path in test_fmus.items():
            body = body.replace("{" + key + "}", str(path).replace("\\", "/"))
        path = tmp_path / name
        path.write_text(body)
        return path

    return write


@pytest.fixture
def paper_scenario() -> Path:
    return REPO / "scenarios" / "paper.toml"


def copy_scenarios(tmp_path: Path) -> Path:
    """The repository's scenarios/ copied into ``tmp_path`` (for tests that edit them)."""
    target = tmp_path / "scenarios"
    shutil.copytree(REPO / "scenarios", target)
    return target
