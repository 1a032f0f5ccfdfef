"""A thin ctypes driver of the native FMUs for the tests: every FMI call returns its status
(never raises, as FMPy's wrappers do), the instance's log is kept, and a call may pass what a
careless host passes (NULL, garbage, the wrong FMU's state).

``Native(folder, "2.0")`` loads the binary of an extracted FMU and instantiates it; its
methods mirror the FMI functions of both versions with the same names (``init``, ``step``,
``get_real`` …), so that one test runs against FMI 2.0 and FMI 3.0.
"""

from __future__ import annotations

import ctypes
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    byref,
    c_bool,
    c_char_p,
    c_double,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
)
from pathlib import Path

from fmpy import read_model_description

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

LOGGER2 = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
LOGGER3 = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)


class Callbacks2(Structure):
    _fields_ = [("logger", LOGGER2), ("allocateMemory", c_void_p), ("freeMemory", c_void_p),
                ("stepFinished", c_void_p), ("componentEnvironment", c_void_p)]


def binary(folder: Path, fmi_version: str) -> Path:
    """The Linux binary of an extracted native FMU."""
    md = read_model_description(str(folder))
    platform = "linux64" if fmi_version == "2.0" else "x86_64-linux"
    return Path(folder) / "binaries" / platform / f"{md.coSimulation.modelIdentifier}.so"


class Native:
    """One instance of a native FMU, FMI 2.0 or 3.0 (module docstring)."""

    def __init__(self, folder, fmi_version: str, name: str = "instance", token=None,
                 logging: bool = False, library=None):
        self.folder, self.version = Path(folder), fmi_version
        self.md = read_model_description(str(folder))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.lib = library or ctypes.CDLL(str(binary(folder, fmi_version)))
        self.messages: list[tuple[int, str, str]] = []
        self.token = self.md.guid if token is None else token
        self.fmi = "fmi2" if fmi_version == "2.0" else "fmi3"
        if fmi_version == "2.0":
            self._logger = LOGGER2(lambda env, n, status, category, message:
                                   self.messages.append((status, category.decode(),
                                                         message.decode())))
            self._callbacks = Callbacks2(logger=self._logger)
            f = self.lib.fmi2Instantiate
            f.restype = c_void_p
            f.argtypes = [c_char_p, c_int, c_char_p, c_char_p, POINTER(Callbacks2), c_int,
                          c_int]
            self.c = f(name.encode(), 1, self.token.encode() if self.token else None,
                       b"file:///", byref(self._callbacks), 0, int(logging))
        else:
            self._logger = LOGGER3(lambda env, status, category, message:
                                   self.messages.append((status, category.decode(),
                                                         message.decode())))
            f = self.lib.fmi3InstantiateCoSimulation
            f.restype = c_void_p
            f.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool, c_bool,
                          c_void_p, c_size_t, c_void_p, LOGGER3, c_void_p]
            self.c = f(name.encode(), self.token.encode() if self.token else None, b"/",
                       False, logging, False, False, None, 0, None, self._logger, None)

    # -- calls -------------------------------------------------------------------------
    def call(self, function: str, *args, argtypes=None) -> int:
        """``fmiN<function>(instance, *args)``: its status."""
        f = getattr(self.lib, self.fmi + function)
        f.restype = c_int
        if argtypes is not None:
            f.argtypes = [c_void_p, *argtypes]
        return f(c_void_p(self.c), *args)

    def errors(self) -> list[str]:
        """The messages of status Error or worse."""
        return [m for status, _, m in self.messages if status >= ERROR]

    def _vrs(self, names):
        refs = [self.vr[n] if isinstance(n, str) else n for n in names]
        return (c_uint * max(len(refs), 1))(*refs), len(refs)

    def get_real(self, *names):
        """(status, values) of Real (Float64) variables, by name or value reference."""
        vrs, n = self._vrs(names)
        values = (c_double * max(n, 1))()
        if self.version == "2.0":
            status = self.call("GetReal", vrs, c_size_t(n), values)
        else:
            status = self.call("GetFloat64", vrs, c_size_t(n), values, c_size_t(n))
        return status, list(values[:n])

    def set_real(self, **values) -> int:
        return self.set_reals(list(values), list(values.values()))

    def set_reals(self, names, numbers) -> int:
        """Set Real (Float64) variables, by name or value reference."""
        vrs, n = self._vrs(names)
        array = (c_double * max(n, 1))(*numbers)
        if self.version == "2.0":
            return self.call("SetReal", vrs, c_size_t(n), array)
        return self.call("SetFloat64", vrs, c_size_t(n), array, c_size_t(n))

    def set_boolean(self, **values) -> int:
        vrs, n = self._vrs(list(values))
        if self.version == "2.0":
            return self.call("SetBoolean", vrs, c_size_t(n),
                             (c_int * n)(*map(int, values.values())))
        return self.call("SetBoolean", vrs, c_size_t(n), (c_bool * n)(*values.values()),
                         c_size_t(n))

    def get_boolean(self, *names):
        vrs, n = self._vrs(names)
        if self.version == "2.0":
            values = (c_int * n)()
            status = self.call("GetBoolean", vrs, c_size_t(n), values)
        else:
            values = (c_bool * n)()
            status = self.call("GetBoolean", vrs, c_size_t(n), values, c_size_t(n))
        return status, [bool(v) for v in values]

    def set_integer(self, **values) -> int:
        vrs, n = self._vrs(list(values))
        array = (c_int * max(n, 1))(*map(int, values.values()))
        if self.version == "2.0":
            return self.call("SetInteger", vrs, c_size_t(n), array)
        return self.call("SetInt32", vrs, c_size_t(n), array, c_size_t(n))

    def set_string(self, **values) -> int:
        vrs, n = self._vrs(list(values))
        array = (c_char_p * max(n, 1))(*(str(v).encode() for v in values.values()))
        if self.version == "2.0":
            return self.call("SetString", vrs, c_size_t(n), array)
        return self.call("SetString", vrs, c_size_t(n), array, c_size_t(n))

    def set(self, **values) -> int:
        """Set variables of any type by name; the worst status."""
        worst = OK
        for name, value in values.items():
            if self.types[name] == "Boolean":
                status = self.set_boolean(**{name: value})
            elif self.types[name] in ("Integer", "Int32"):
                status = self.set_integer(**{name: value})
            elif self.types[name] == "String":
                status = self.set_string(**{name: value})
            else:
                status = self.set_real(**{name: value})
            worst = max(worst, status)
        return worst

    def enter_initialization(self, start_time: float = 0.0) -> int:
        if self.version == "2.0":
            status = self.call("SetupExperiment", c_int(0), c_double(0.0), c_double(start_time),
                               c_int(0), c_double(0.0))
            return max(status, self.call("EnterInitializationMode"))
        return self.call("EnterInitializationMode", c_bool(False), c_double(0.0),
                         c_double(start_time), c_bool(False), c_double(0.0))

    def exit_initialization(self) -> int:
        return self.call("ExitInitializationMode")

    def init(self, start_time: float = 0.0, **params) -> int:
        """Initialise with ``params`` set in initialization mode; the worst status."""
        worst = self.enter_initialization(start_time)
        worst = max(worst, self.set(**params))
        return max(worst, self.exit_initialization())

    def step(self, t: float, h: float) -> int:
        if self.version == "2.0":
            return self.call("DoStep", c_double(t), c_double(h), c_int(1))
        event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double()
        return self.call("DoStep", c_double(t), c_double(h), c_bool(True), byref(event),
                         byref(terminate), byref(early), byref(last))

    # -- FMU states --------------------------------------------------------------------
    def _state_name(self, what: str) -> str:
        return what.replace("state", "state" if self.version == "2.0" else "State")

    def get_state(self, state=None):
        """(status, state pointer)."""
        state = c_void_p(state)
        return self.call(self._state_name("GetFMUstate"), byref(state)), state.value

    def set_state(self, state) -> int:
        return self.call(self._state_name("SetFMUstate"), c_void_p(state))

    def free_state(self, state) -> int:
        state = c_void_p(state)
        return self.call(self._state_name("FreeFMUstate"), byref(state))

    def serialize(self, state):
        """(status, bytes) of a state."""
        size = c_size_t()
        status = self.call(self._state_name("SerializedFMUstateSize"), c_void_p(state),
                           byref(size))
        if status != OK:
            return status, b""
        buffer = ctypes.create_string_buffer(size.value)
        status = self.call(self._state_name("SerializeFMUstate"), c_void_p(state), buffer,
                           size)
        return status, buffer.raw

    def deserialize(self, data: bytes):
        """(status, state pointer) of serialized bytes."""
        state = c_void_p()
        buffer = ctypes.create_string_buffer(data, len(data))
        name = "DeSerializeFMUstate" if self.version == "2.0" else "DeserializeFMUState"
        status = self.call(name, buffer, c_size_t(len(data)), byref(state))
        return status, state.value

    def reset(self) -> int:
        return self.call("Reset")

    def terminate(self) -> int:
        return self.call("Terminate")

    def free(self) -> None:
        f = getattr(self.lib, self.fmi + "FreeInstance")
        f.restype, f.argtypes = None, [c_void_p]
        f(c_void_p(self.c))
