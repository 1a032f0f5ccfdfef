"""quadcosim as an installed tool: the wheel, installed into a fresh virtual environment, run
from an empty folder with no C compiler on PATH and no checkout in sight, does the main job
and gives the same bits as this checkout.

The wheel is built from this checkout (``pip wheel``), installed with its dependencies from
the package index into a new venv (pip's cache makes a second install quick; without
byte-compiling them), and every
command runs with ``PATH`` holding only that venv's ``bin/``, ``HOME`` and the XDG folders in
a temporary folder: results and FMUs go to the documented per-user places.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from quadcosim.cli import main

from ..conftest import REPO


def run(command, env, cwd, timeout=900) -> subprocess.CompletedProcess:
    done = subprocess.run([str(c) for c in command], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, f"{command}: exit {done.returncode}\n{done.stderr[-3000:]}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(wheel, venv's bin folder, environment, empty working folder)."""
    tmp = tmp_path_factory.mktemp("installed")
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", tmp / "dist",
         REPO], dict(os.environ), tmp)
    wheel = next((tmp / "dist").glob("quadcosim-*.whl"))
    run([sys.executable, "-m", "venv", tmp / "venv"], dict(os.environ), tmp)
    bin_dir = tmp / "venv" / "bin"
    # --no-compile: pip's byte-compilation of the dependencies is half of the install's time
    # (55 s against 25 s here); the modules compile when first imported instead
    run([bin_dir / "python", "-m", "pip", "install", "--quiet", "--no-compile",
         "--disable-pip-version-check", wheel], dict(os.environ), tmp)
    home = tmp / "home"
    home.mkdir()
    env = {"PATH": str(bin_dir), "HOME": str(home), "LANG": "C.UTF-8",
           "XDG_DATA_HOME": str(home / "data"), "XDG_CACHE_HOME": str(home / "cache"),
           "TMPDIR": str(tmp)}
    work = tmp / "empty"
    work.mkdir()
    return wheel, bin_dir, env, work


def test_the_wheel_carries_the_scenarios_and_the_compiled_parts(installed):
    wheel, bin_dir, env, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    assert "quadcosim/scenarios/paper.toml" in names
    assert "quadcosim/scenarios/tracking/slalom.csv" in names
    assert any(n.startswith("quadcosim/fmus/_shim.") and n.endswith(".so") for n in names)
    assert any(n.startswith("quadcosim/models/_kernels.") and n.endswith(".so") for n in names)
    assert shutil.which("cc", path=env["PATH"]) is None
    assert shutil.which("gcc", path=env["PATH"]) is None
    assert wheel.stat().st_size < 2_000_000


def test_run_with_no_argument_and_by_name_gives_the_checkouts_bits(installed, tmp_path,
                                                                   project_fmus):
    _, bin_dir, env, work = installed
    done = run([bin_dir / "quadcosim", "run", "--no-progress"], env, work)
    results = Path(env["XDG_DATA_HOME"]) / "quadcosim" / "results"
    assert f"results in {results / 'paper'}/" in done.stdout
    run([bin_dir / "quadcosim", "run", "enhanced", "--no-progress", "--no-plots"], env, work)
    assert list(work.iterdir()) == []  # nothing left in the working folder
    fmus = Path(env["XDG_CACHE_HOME"]) / "quadcosim" / "fmus"
    assert sorted(p.name for p in fmus.glob("*.fmu")) == sorted(f"{n}.fmu" for n in project_fmus)
    for name in ("paper", "enhanced"):
        assert main(["run", name, "--out", str(tmp_path / name), "--no-progress",
                     "--no-plots"]) == 0
        ours = (tmp_path / name / "results.csv").read_bytes()
        assert (results / name / "results.csv").read_bytes() == ours, name


def test_a_packaged_campaign_runs_by_name_from_the_wheel(installed, tmp_path):
    """Four samples of the inertia campaign, by name: the checkout's rows, bit for bit."""
    _, bin_dir, env, work = installed
    run([bin_dir / "quadcosim", "sweep", "paper-inertia", "--samples", "4", "--workers", "1",
         "--no-progress", "--no-plots"], env, work)
    table = Path(env["XDG_DATA_HOME"]) / "quadcosim" / "results" / "campaigns" / \
        "paper-inertia" / "samples.csv"
    assert main(["sweep", "paper-inertia", "--samples", "4", "--workers", "1", "--out",
                 str(tmp_path / "ours"), "--no-progress", "--no-plots"]) == 0
    from quadcosim.campaigns.files import read_samples

    columns, theirs = read_samples(table)
    _, ours = read_samples(tmp_path / "ours" / "samples.csv")
    assert len(theirs) == 4 and all(row["status"] == "ok" for row in theirs)
    metrics = [c for c in columns if c not in ("wall_time_s", "worker")]
    assert [[row[c] for c in metrics] for row in theirs] == \
        [[row[c] for c in metrics] for row in ours]


def test_report_and_the_api_run_from_the_wheel(installed, tmp_path):
    _, bin_dir, env, work = installed
    run([bin_dir / "quadcosim", "report", "--no-progress"], env, work)
    report = Path(env["XDG_DATA_HOME"]) / "quadcosim" / "results" / "report"
    verdicts = json.loads((report / "report.json").read_text())["verdicts"]
    assert verdicts and all(v["verdict"] == "PASS" for v in verdicts)
    code = ("import hashlib, quadcosim\n"
            "frame = quadcosim.simulate('paper').to_pandas()\n"
            "print(frame.shape, frame.index.name, quadcosim.__file__)\n"
            "print(hashlib.sha256(frame.to_numpy().tobytes()).hexdigest())\n")
    done = run([bin_dir / "python", "-c", code], env, work)
    shape, digest = done.stdout.splitlines()[-2:]
    assert shape.startswith("(40001, 41) time ") and str(bin_dir.parent) in shape
    import hashlib

    import quadcosim

    ours = quadcosim.simulate("paper").to_pandas()
    assert digest == hashlib.sha256(ours.to_numpy().tobytes()).hexdigest()
