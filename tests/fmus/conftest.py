"""Shared fixtures: the three FMUs built once per test session, a small FMPy loader, and what
the host tests share (a clean environment, the minimal C host, extracted FMUs)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import calloc as _calloc
from fmpy import extract, read_model_description
from fmpy import free as _free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)


@pytest.fixture(scope="session")
def fmus(project_fmus):
    """The project's FMUs (tests/conftest.py builds them once per session)."""
    return project_fmus


class Instance:
    """An FMU instance through FMPy with its log captured in ``messages``."""

    def __init__(self, path, name="instance", unzipped=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped or extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        # keep this instance's messages for assertions instead of printing them (not through
        # FMPy's logger proxy: it routes every instance to the last registered callback; the
        # status shim sends each message as a ready string)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_free)
        self.fmu.instantiate(loggingOn=False, callbacks=self.callbacks)

    def _log(self, env, instance, status, category, message):
        self.messages.append((status, message.decode()))

    def errors(self):
        return [m for status, m in self.messages if status >= 3]

    def init(self, start_time=0.0, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**params)
        self.fmu.exitInitializationMode()
        return self

    def set(self, **values):
        for name, value in values.items():
            vr = [self.vr[name]]
            if isinstance(value, bool):
                self.fmu.setBoolean(vr, [value])
            elif isinstance(value, int):
                self.fmu.setInteger(vr, [value])
            elif isinstance(value, str):
                self.fmu.setString(vr, [value])
            else:
                self.fmu.setReal(vr, [value])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def free(self):
        self.fmu.freeInstance()


@pytest.fixture(name="Instance")
def instance_class():
    return Instance


HOSTRUN = Path(__file__).resolve().parent / "hostrun.py"


def clean_environment(home: Path, **extra: str) -> dict[str, str]:
    """What a user's shell without any Python set-up has: no LD_PRELOAD, PYTHONHOME,
    PYTHONPATH or VIRTUAL_ENV, and no virtual environment on PATH."""
    return {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": str(home), "LANG": "C.UTF-8",
            **extra}


@pytest.fixture(name="clean_environment", scope="session")
def clean_environment_fixture():
    return clean_environment


def extract_to(fmu: Path, folder: Path) -> Path:
    """``fmu`` unzipped into ``folder`` (created)."""
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder


@pytest.fixture(scope="session")
def minimal_host(tmp_path_factory) -> Path:
    """fmus/host/minimal_host.c compiled (a test that cannot compile it fails)."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler, "the host tests need a C compiler (cc or gcc)"
    host = tmp_path_factory.mktemp("host") / "minimal_host"
    source = Path(__file__).resolve().parents[2] / "fmus" / "host" / "minimal_host.c"
    subprocess.run([compiler, "-O2", "-Wall", "-Werror",
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(host), str(source),
                    "-ldl", "-lm"], check=True)
    return host


@pytest.fixture(scope="session")
def extracted(fmus, tmp_path_factory) -> dict[str, Path]:
    """Every project FMU unzipped once, one folder each, kept for the session."""
    root = tmp_path_factory.mktemp("extracted")
    return {name: extract_to(path, root / name) for name, path in fmus.items()}


def start_hostrun(args: list[str], tmp: Path) -> subprocess.Popen:
    """Start ``hostrun.py`` in a subprocess with a private TMPDIR (the hosts extract there)."""
    tmp.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp)}
    return subprocess.Popen([sys.executable, str(HOSTRUN), *map(str, args)], env=env,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


@pytest.fixture(name="start_hostrun", scope="session")
def start_hostrun_fixture():
    return start_hostrun
