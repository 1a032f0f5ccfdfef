"""Hosts without Python: the minimal C master (fmus/host/minimal_host.c) in a clean
environment, the FMU binary bringing up the recorded Python, its override and its failures;
the generated docs."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadcosim.fmus import build, docs
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.parameters import STATE_NAMES, paper_disturbances

STATE = list(STATE_NAMES)  # the plant's outputs, in their order


def run(host, args, env, timeout=120):
    return subprocess.run([str(host), *map(str, args)], env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("name,inputs,output,expected", [
    # hover thrust m g: z stays at z0 = 0.5 m
    ("QuadrotorPlant", ["U1=7.2594"], "z", 0.5),
    # kd = sqrt(w2^2 + 2 w1 w3) / w1 of eq. 41
    ("HinfAttitudeController", [], "kd", (0.5**2 + 2 * 0.05 * 5.0) ** 0.5 / 0.05),
    # N2_z * sample_time
    ("ESSPCController", [], "prediction_time_z", 0.6),
])
def test_each_fmu_runs_in_the_minimal_c_host_without_any_python_setup(
        minimal_host, extracted, clean_environment, tmp_path, name, inputs, output, expected):
    done = run(minimal_host, ["fmu", extracted[name], 0.001, 1000, *inputs, output],
               clean_environment(tmp_path))
    assert done.returncode == 0, done.stderr
    t, value = map(float, done.stdout.splitlines()[-1].split())
    assert t == pytest.approx(1.0)
    assert value == pytest.approx(expected, abs=1e-12)


def test_the_c_master_runs_the_paper_loop_of_the_three_fmus_exactly(
        minimal_host, extracted, clean_environment, tmp_path):
    """A plain C master stepping all three FMUs at 1 ms (Gauss-Seidel E-SSPC -> H-infinity ->
    plant, the E-SSPC sampling itself every 0.2 s) with the paper's disturbance steps, in a
    process without Python and without any environment set-up, equals the in-process loop
    quadcosim.models.closed_loop to the last bit over the 40 s."""
    done = run(minimal_host, ["loop", extracted["QuadrotorPlant"], extracted["ESSPCController"],
                              extracted["HinfAttitudeController"], 40,
                              *(f"{d.time}:{d.channel}={d.value}" for d in paper_disturbances())],
               clean_environment(tmp_path), timeout=300)
    assert done.returncode == 0, done.stderr
    got = np.loadtxt(done.stdout.splitlines())
    ref = simulate(ClosedLoopConfig(stop_time=40.0, disturbances=paper_disturbances()))
    expected = np.column_stack([ref.time] + [ref[f"plant.{s}"] for s in STATE])
    assert got.shape == expected.shape == (40001, 13)
    assert np.abs(got - expected).max() == 0.0


def copy_with_record(source, target, record: str):
    """The extracted FMU ``source`` copied to ``target`` with another Python record."""
    shutil.copytree(source, target)
    (target / "resources" / "quadcosim_python.txt").write_text(record)
    return target


def fatal_message(done) -> str:
    assert done.returncode == 1 and "instantiation failed" in done.stderr, done.stderr
    fatal = [line for line in done.stderr.splitlines() if "status 4 logStatusFatal" in line]
    assert len(fatal) == 1, done.stderr
    return fatal[0]


def test_a_missing_libpython_is_one_fatal_message_naming_what_was_looked_for(
        minimal_host, extracted, clean_environment, tmp_path):
    record = (extracted["QuadrotorPlant"] / "resources" / "quadcosim_python.txt").read_text()
    moved = record.replace("library=", "library=/nonexistent")
    broken = copy_with_record(extracted["QuadrotorPlant"], tmp_path / "plant", moved)
    message = fatal_message(run(minimal_host, ["fmu", broken, 0.001, 1, "z"],
                                clean_environment(tmp_path)))
    library = next(line[8:] for line in record.splitlines() if line.startswith("library="))
    assert f"its libpython /nonexistent{library} (from {broken}/resources/quadcosim_python.txt " \
           "(recorded at build time)) cannot be loaded" in message


def test_a_missing_record_names_it_and_the_override_variable(
        minimal_host, extracted, clean_environment, tmp_path):
    broken = shutil.copytree(extracted["QuadrotorPlant"], tmp_path / "plant")
    (broken / "resources" / "quadcosim_python.txt").unlink()
    message = fatal_message(run(minimal_host, ["fmu", broken, 0.001, 1, "z"],
                                clean_environment(tmp_path)))
    assert f"the record of the build's Python {broken}/resources/quadcosim_python.txt cannot be " \
           "read: No such file or directory (or set QUADCOSIM_FMU_PYTHON to a python3.11 " \
           "executable)" in message


def test_the_override_variable_names_the_python_to_bring_up(
        minimal_host, extracted, clean_environment, tmp_path):
    """QUADCOSIM_FMU_PYTHON wins over the record (here a record that points nowhere): the FMU
    asks that python for its libpython, prefix and sys.path and runs."""
    broken = copy_with_record(extracted["QuadrotorPlant"], tmp_path / "plant", "version=3.11\n")
    env = clean_environment(tmp_path, QUADCOSIM_FMU_PYTHON=sys.executable)
    done = run(minimal_host, ["fmu", broken, 0.001, 10, "U1=7.2594", "z"], env)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout.split()[-1]) == pytest.approx(0.5, abs=1e-12)


def test_an_override_that_cannot_run_or_has_another_version_is_a_fatal_message(
        minimal_host, extracted, clean_environment, tmp_path):
    plant = extracted["QuadrotorPlant"]
    env = clean_environment(tmp_path, QUADCOSIM_FMU_PYTHON="/nonexistent/python3")
    message = fatal_message(run(minimal_host, ["fmu", plant, 0.001, 1, "z"], env))
    assert "there is no Python in this process, and QUADCOSIM_FMU_PYTHON=/nonexistent/python3 " \
           "cannot be used: cannot run it: No such file or directory" in message
    # an executable that describes itself as another Python version (as python3.12 would)
    other = tmp_path / "python3.12"
    other.write_text("#!/bin/sh\nprintf 'version=3.12\\nlibrary=\\nexecutable=%s\\n"
                     "base_executable=x\\nprefix=x\\nexec_prefix=x\\nbase_prefix=x\\n"
                     f"base_exec_prefix=x\\n' {other}\n")
    other.chmod(0o755)
    env = clean_environment(tmp_path, QUADCOSIM_FMU_PYTHON=str(other))
    message = fatal_message(run(minimal_host, ["fmu", plant, 0.001, 1, "z"], env))
    assert f"QUADCOSIM_FMU_PYTHON={other} describes Python 3.12, but this FMU's binary was " \
           "compiled for Python 3.11 (set QUADCOSIM_FMU_PYTHON to a python3.11 executable)" \
           in message


def test_a_preloaded_but_uninitialised_libpython_is_brought_up_the_same_way(
        minimal_host, extracted, clean_environment, tmp_path):
    """The old recipe (LD_PRELOAD of libpython) still works: the FMU initialises that library
    with the recorded prefixes and module search path; PYTHONHOME and PYTHONPATH, here
    pointing nowhere, are not read."""
    record = (extracted["QuadrotorPlant"] / "resources" / "quadcosim_python.txt").read_text()
    library = next(line[8:] for line in record.splitlines() if line.startswith("library="))
    env = clean_environment(tmp_path, LD_PRELOAD=library, PYTHONHOME="/nonexistent",
                            PYTHONPATH="/nonexistent")
    done = run(minimal_host, ["fmu", extracted["QuadrotorPlant"], 0.001, 10, "U1=7.2594", "z"],
               env)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout.split()[-1]) == pytest.approx(0.5, abs=1e-12)


def test_the_recorded_python_is_the_build_interpreter(fmus):
    """The record names the build's own interpreter (the virtual environment), its shared
    libpython and its module search path (where numpy is)."""
    import numpy

    record = zipfile.ZipFile(fmus["QuadrotorPlant"]).read(build.PYTHON_RECORD).decode()
    facts = {}
    for line in record.splitlines():
        key, _, value = line.partition("=")
        facts.setdefault(key, []).append(value)
    assert facts["executable"] == [sys.executable]
    assert facts["prefix"] == [sys.prefix] and facts["base_prefix"] == [sys.base_prefix]
    assert facts["version"] == [f"{sys.version_info[0]}.{sys.version_info[1]}"]
    version = facts["version"][0]
    library = Path(facts["library"][0])
    assert library.is_file() and library.name.startswith(f"libpython{version}.so")
    assert str(Path(numpy.__file__).parents[1]) in facts["path"]


def test_docs_generated_blocks_are_current(fmus):
    for doc in (docs.DOC, docs.HOSTS_DOC):
        text = doc.read_text()
        assert docs.render(text, fmus) == text, "run: python -m quadcosim.fmus.regenerate_docs"
