"""The documented recipe for a non-Python FMI host (docs/fmus.md), and the generated docs."""

from __future__ import annotations

import os
import re
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import fmpy
import pytest

from quadcosim.fmus import docs

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_plant_fmu_runs_in_a_minimal_c_host(fmus, tmp_path):
    host = tmp_path / "minimal_host"
    subprocess.run(["cc", "-O2", f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(host),
                    str(ROOT / "fmus/host/minimal_host.c"), "-ldl"], check=True)
    unzipped = tmp_path / "plant"
    with zipfile.ZipFile(fmus["QuadrotorPlant"]) as zf:
        zf.extractall(unzipped)
    guid = re.search(r'guid="([^"]+)"', (unzipped / "modelDescription.xml").read_text())[1]
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    # only what docs/fmus.md says: libpython, PYTHONHOME, a site-packages with numpy
    env = {"PATH": os.environ.get("PATH", ""), "LD_PRELOAD": str(libpython),
           "PYTHONHOME": sys.base_prefix, "PYTHONPATH": site.getsitepackages()[0]}
    done = subprocess.run([str(host), str(unzipped), "QuadrotorPlant", guid, "0.001", "1000",
                           "0", "7.2594", "12"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.split("\n")
    t, z = map(float, lines[999].split())
    assert t == pytest.approx(1.0)
    assert z == pytest.approx(0.5 + 0.5 * (7.2594 / 0.74 - 9.81) * 1.0, abs=1e-9)


def test_docs_interface_tables_are_current(fmus):
    text = docs.DOC.read_text()
    assert docs.render(text, fmus) == text, "run: python -m quadcosim.fmus.docs"


def test_binary_handed_back_by_the_loader_after_its_folder_was_deleted(fmus, tmp_path):
    """The dynamic loader identifies a library by device and inode: a host that deletes an
    extracted FMU and extracts it again can be handed the old, still loaded copy of the FMU
    binary, whose file name points into the deleted folder. The shim must find pythonfmu's
    library from the resource location of the instantiation, not from its own file name."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = fmus["QuadrotorPlant"]
    md = read_model_description(str(path))
    binary = Path("binaries/linux64/QuadrotorPlant.so")
    first_dir = Path(extract(str(path), unzipdir=str(tmp_path / "first")))
    # loaded but never instantiated (a master that stopped at a scenario error), kept loaded
    FMU2Slave(guid=md.guid, unzipDirectory=str(first_dir), modelIdentifier="QuadrotorPlant",
              instanceName="first")
    second_dir = tmp_path / "second"
    shutil.copytree(first_dir, second_dir)
    (second_dir / binary).unlink()
    os.link(first_dir / binary, second_dir / binary)  # same inode: the loaded copy is reused
    shutil.rmtree(first_dir)
    second = FMU2Slave(guid=md.guid, unzipDirectory=str(second_dir),
                       modelIdentifier="QuadrotorPlant", instanceName="second")
    second.instantiate()
    second.setupExperiment(startTime=0.0)
    second.enterInitializationMode()
    second.exitInitializationMode()
    second.doStep(0.0, 1e-3)
    assert second.getReal([md.modelVariables[12].valueReference]) == [0.5 - 0.5 * 9.81e-6]
    second.fmi2FreeInstance(second.component)
