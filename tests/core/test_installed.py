"""quadcosim as an installed tool: the wheel, installed into a fresh virtual environment, run
from an empty folder with no C compiler on PATH and no checkout in sight, does the main job
and gives the same bits as this checkout.

The wheel is built from this checkout (``pip wheel``), installed with its dependencies from
the package index into a new venv (pip's cache makes a second install quick; without
byte-compiling them), and every
command runs with ``PATH`` holding only that venv's ``bin/``, ``HOME`` and the XDG folders in
a temporary folder: results and FMUs go to the documented per-user places.

The wheel carries the native FMUs prebuilt (setup.py): its build runs the checkout's native
build into ``build/fmus/native/``, which the session's ``native_fmus`` shares (one build
between them, whichever comes first; the content hash keeps either from reusing a stale FMU),
and the packaged archives must be those files byte for byte. That a fresh build gives the
same bytes is the native build's reproducibility, tested in tests/fmus/test_native.py.
"""

from __future__ import annotations

import io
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
    # about 0.6 MB, and 2.2 MB of native FMUs (8 archives with Linux and Windows binaries)
    assert wheel.stat().st_size < 3_500_000


def test_the_wheel_carries_the_checkouts_native_fmus_byte_for_byte(installed, native_fmus):
    """The 8 native FMUs, each the archive this checkout builds, with its Windows binary (CI
    has mingw-w64; a wheel built without it would lack them, and its build records say so)."""
    wheel = installed[0]
    from quadcosim.fmus.native import build as native
    from quadcosim.places import PREBUILT_NATIVE

    def member(path: Path) -> str:  # build/fmus/native/fmi2/X.fmu -> quadcosim/…/fmi2/X.fmu
        return f"quadcosim/{PREBUILT_NATIVE}/{path.relative_to(native.DEFAULT_OUT).as_posix()}"

    with zipfile.ZipFile(wheel) as archive:
        packaged = {n for n in archive.namelist() if n.startswith(f"quadcosim/{PREBUILT_NATIVE}/")}
        assert packaged == {member(p) for p in native_fmus.values()} and len(packaged) == 8
        for (name, version), path in native_fmus.items():
            data = archive.read(member(path))
            assert data == path.read_bytes(), path
            with zipfile.ZipFile(io.BytesIO(data)) as fmu:
                info = json.loads(fmu.read(native.BUILD_INFO))
            assert info["platforms"] == [native.PLATFORM_FOLDERS[version, "linux"],
                                         native.PLATFORM_FOLDERS[version, "windows"]], path
            if name == native.DAQP_FMU:  # the QP solver compiled in, from DAQP's sdist
                assert str(info["daqp"]).startswith("daqp-"), path


@pytest.fixture(scope="module")
def checkout_paper(tmp_path_factory, project_fmus) -> bytes:
    """results.csv of this checkout's own run of the paper's scenario (``make paper``'s)."""
    out = tmp_path_factory.mktemp("checkout") / "paper"
    assert main(["run", "paper", "--out", str(out), "--no-progress", "--no-plots"]) == 0
    return (out / "results.csv").read_bytes()


def test_run_with_no_argument_and_by_name_gives_the_checkouts_bits(installed, tmp_path,
                                                                   project_fmus,
                                                                   checkout_paper):
    _, bin_dir, env, work = installed
    done = run([bin_dir / "quadcosim", "run", "--no-progress"], env, work)
    results = Path(env["XDG_DATA_HOME"]) / "quadcosim" / "results"
    assert f"results in {results / 'paper'}/" in done.stdout
    run([bin_dir / "quadcosim", "run", "enhanced", "--no-progress", "--no-plots"], env, work)
    assert list(work.iterdir()) == []  # nothing left in the working folder
    fmus = Path(env["XDG_CACHE_HOME"]) / "quadcosim" / "fmus"
    assert sorted(p.name for p in fmus.glob("*.fmu")) == sorted(f"{n}.fmu" for n in project_fmus)
    assert (results / "paper" / "results.csv").read_bytes() == checkout_paper
    assert main(["run", "enhanced", "--out", str(tmp_path / "enhanced"), "--no-progress",
                 "--no-plots"]) == 0
    ours = (tmp_path / "enhanced" / "results.csv").read_bytes()
    assert (results / "enhanced" / "results.csv").read_bytes() == ours


@pytest.mark.parametrize("flavour", ["native", "native-fmi3"])
def test_the_native_flavours_run_the_wheels_prebuilt_fmus(installed, checkout_paper, flavour,
                                                          tmp_path):
    """``--fmus native`` / ``native-fmi3`` from the empty folder, with no C compiler on PATH:
    every instance runs the wheel's prebuilt FMU of that FMI version (summary.json's paths),
    nothing is compiled or downloaded (no native build nor DAQP sources in the user's cache),
    and results.csv is the checkout's own run, bit for bit."""
    _, bin_dir, env, work = installed
    for compiler in ("cc", "gcc", "x86_64-w64-mingw32-gcc"):
        assert shutil.which(compiler, path=env["PATH"]) is None, compiler
    out = tmp_path / flavour
    done = run([bin_dir / "quadcosim", "run", "--fmus", flavour, "--out", out, "--no-progress",
                "--no-plots"], env, work)
    version = {"native": "2.0", "native-fmi3": "3.0"}[flavour]
    assert f"{flavour} FMUs (FMI {version})" in done.stdout
    assert list(work.iterdir()) == []
    assert (out / "results.csv").read_bytes() == checkout_paper
    from quadcosim.places import PREBUILT_NATIVE

    site = next((bin_dir.parent / "lib").glob("python3*/site-packages"))
    folder = site / "quadcosim" / PREBUILT_NATIVE / ("fmi2" if version == "2.0" else "fmi3")
    instances = json.loads((out / "summary.json").read_text())["instances"]
    assert {name: (Path(i["fmu"]), i["flavour"], i["fmi_version"])
            for name, i in instances.items()} == {
        "plant": (folder / "QuadrotorPlant.fmu", flavour, version),
        "mpc": (folder / "ESSPCController.fmu", flavour, version),
        "hinf": (folder / "HinfAttitudeController.fmu", flavour, version)}
    cache = Path(env["XDG_CACHE_HOME"]) / "quadcosim"
    assert not (cache / "fmus" / "native").exists() and not (cache / "daqp").exists()
    from quadcosim.paper.project import prebuilt_fmus

    assert prebuilt_fmus(flavour) is None  # a checkout builds its own (build/fmus/native/)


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
