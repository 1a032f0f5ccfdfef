"""Shared fixtures: the three FMUs built once per test session, and a small FMPy loader."""

from __future__ import annotations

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

from quadcosim.fmus.build import build_all


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    return build_all(tmp_path_factory.mktemp("fmus"))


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
