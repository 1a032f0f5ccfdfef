"""Slaves: the running FMU instances the algorithm steps, and the protocol they follow.

:class:`Slave` is an instance of an FMI 2.0 or FMI 3.0 co-simulation FMU on FMPy
(``Slave(instance)`` is an :class:`Fmi2Slave` on ``FMU2Slave`` or an :class:`Fmi3Slave` on
``FMU3Slave``, by the FMU's version): it loads and instantiates the FMU, sets the scenario's
parameters, initialises it and frees it. The two differ only in the calls whose signatures
differ (instantiation, the typed setters, initialisation, the hot path's three calls); the
rest is one code. The hot path is a closure made once per instance by
:meth:`Slave.exchange_function`: fmi2SetReal, fmi2DoStep, fmi2GetReal (fmi3SetFloat64,
fmi3DoStep, fmi3GetFloat64) through the function pointers FMPy has loaded, with precomputed
value-reference arrays and buffers, each status checked (FMPy's ``doStep`` would drop it, and
its wrappers build ctypes arrays on every call). Log messages of the FMU are collected per
instance so that an error names them.

FMI 3.0 is used as a co-simulation FMU in step mode only: instantiated without event mode,
early return or intermediate variables (no intermediate update), no clocks, no
configuration mode; fmi3EnterInitializationMode gets the start and stop time and no
tolerance; variables are scalars set with the setter of their FMI 3.0 type.

Anything with the methods of :class:`SlaveProtocol` can be stepped by the algorithm; the
orchestrator's tests use a pure-Python slave (as libcosim's tests use a mock slave).
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import shutil
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np

from quadcosim.errors import SimulationError, UserError

from .structure import Instance, ModelVariable

#: Set once any instance in this process returned fmi2Fatal or fmi3Fatal. The standard then
#: allows no further call into that FMU, and a pythonfmu FMU leaves the shared interpreter
#: damaged after the Python exception behind it: the command line ends the process without
#: the interpreter's own clean-up (which can then abort) once every result file is written
#: (quadcosim.cli).
FATAL_IN_PROCESS = False

#: The status names by value, of FMI 2.0 and of FMI 3.0 (which has no pending status).
STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
FMI3_STATUS_NAMES = ("fmi3OK", "fmi3Warning", "fmi3Discard", "fmi3Error", "fmi3Fatal")
MAX_KEPT_MESSAGES = 200

#: Set the Real inputs + doStep + get the Real outputs of one instance at (t, h) (both in s);
#: raises SimulationError.
Exchange = Callable[[float, float], None]


class SlaveProtocol(Protocol):
    """What the algorithm needs of an instance (see :class:`Slave`)."""

    name: str
    warnings: int

    def setup(self, start_time: float, stop_time: float) -> None:
        """Set up the experiment, set the scenario's parameters, enter initialisation mode.

        Parameters
        ----------
        start_time, stop_time : float
            The experiment's interval (s).
        """

    def exit_initialization(self) -> None:
        """Leave initialisation mode."""

    def read_reals(self, value_references: np.ndarray, out: np.ndarray) -> None:
        """Read Real (FMI 3.0: Float64) variables.

        Parameters
        ----------
        value_references : array of uint32
            What to read.
        out : array of float64
            Where the values go.
        """

    def exchange_function(self, in_vr: np.ndarray, in_buf: np.ndarray, out_vr: np.ndarray,
                          out_buf: np.ndarray) -> Exchange:
        """A function ``exchange(t, h)``: set the inputs, step, read the outputs.

        Parameters
        ----------
        in_vr, out_vr : array of uint32
            Value references of the inputs set and the outputs read.
        in_buf, out_buf : array of float64
            The buffers they are taken from and put into (kept by the caller).
        """

    def free(self) -> None:
        """Terminate and free the instance."""


def one_line(text: str) -> str:
    """Collapse a (possibly multi-line) FMU message to one line.

    Parameters
    ----------
    text : str
        The message (or an exception, converted with ``str``).
    """
    return " | ".join(part.strip() for part in str(text).splitlines() if part.strip())


_EXTRACTED: dict[str, Path] = {}
_EXTRACT_ROOT: list[Path] = []


def extracted_fmu(fmu_path: Path) -> Path:
    """The folder this process extracted an FMU into, extracting it on first use.

    Parameters
    ----------
    fmu_path : Path
        The ``.fmu`` file.

    Notes
    -----
    One folder per FMU content (SHA-256) and process, shared by every instance and run: the
    FMU's shared library is then loaded once and reused (a new folder per run would load one
    more copy each time, since the libraries are never unloaded — see :meth:`Slave.free`), and
    no folder of a loaded library is ever deleted while the process lives (the dynamic loader
    can hand back a loaded library for a new file that reuses a deleted one's inode). The
    folders are removed when the process exits.
    """
    from fmpy import extract

    digest = hashlib.sha256(Path(fmu_path).read_bytes()).hexdigest()
    if digest not in _EXTRACTED:
        if not _EXTRACT_ROOT:
            _EXTRACT_ROOT.append(Path(tempfile.mkdtemp(prefix="quadcosim-fmus-")))
            atexit.register(shutil.rmtree, _EXTRACT_ROOT[0], True)
        target = _EXTRACT_ROOT[0] / digest[:16]
        partial = target.with_name(target.name + ".partial")
        shutil.rmtree(partial, ignore_errors=True)
        extract(str(fmu_path), str(partial))
        partial.rename(target)
        _EXTRACTED[digest] = target
    return _EXTRACTED[digest]


#: pythonfmu's exported clean-up function (the binary of an FMU built with plain pythonfmu).
PYTHONFMU_RELEASE = "finalizePythonInterpreter"
_INSTANTIATION = threading.Lock()


def release_pythonfmu_helper(library: ctypes.CDLL) -> bool:
    """Release the interpreter helper a plain pythonfmu FMU keeps, if ``library`` is one.

    Parameters
    ----------
    library : ctypes.CDLL
        The FMU's loaded binary, right after an fmi2Instantiate.

    Returns
    -------
    bool
        Whether the library is a pythonfmu binary (and the helper was released).

    Notes
    -----
    pythonfmu 0.7 keeps a static ``shared_ptr<PyState>`` and releases it twice at process
    exit: its C++ static destructor runs, then its destructor function
    ``finalizePythonInterpreter`` assigns to the destroyed object, a use-after-free on the
    freed control block (valgrind: "Invalid read ... inside a block of size 128 free'd").
    Whether that corrupts the heap depends on what the block is by then, so a process that
    loaded such an FMU aborts at exit now and then ("corrupted double-linked list", exit code
    134, after every result was written). Calling the function once the instance exists
    empties the static early — the instance holds its own reference, and in a Python host the
    helper owns no interpreter (pythonfmu's ``PyState`` only finalises one it started) — so
    nothing is left to release at exit. The project's FMUs do the same inside their status
    shim; this covers FMUs built with pythonfmu alone.
    """
    try:
        release = getattr(library, PYTHONFMU_RELEASE)
    except AttributeError:
        return False
    release.argtypes, release.restype = [], None
    release()
    return True


def _uint_array(values) -> ctypes.Array:
    values = [int(v) for v in values]
    return (ctypes.c_uint * len(values))(*values)


def _double_pointer(buffer: np.ndarray):
    return buffer.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value


class Slave:
    """An instantiated FMU of a scenario instance, FMI 2.0 or 3.0.

    ``Slave(instance)`` makes an :class:`Fmi2Slave` or an :class:`Fmi3Slave`, by the FMI
    version of the instance's FMU (:attr:`~.structure.FmuDescription.fmi_version`): this
    class has everything the two share (extraction, the FMU's log, status checks and error
    lines, the order of the set-up, parameters, the compiled stepper's function pointers,
    freeing); each subclass has only the calls whose signatures differ (instantiation, the
    typed setters, entering initialisation, reading Reals, the hot path's closure).

    Parameters
    ----------
    instance : Instance
        The scenario's description of the instance.

    Attributes
    ----------
    messages : list of (int, str)
        The FMU's log messages (status, text on one line), the first
        :data:`MAX_KEPT_MESSAGES`.
    warnings : int
        Messages logged with the warning status.
    failed, fatal : bool
        Whether a call returned a status above warning, or the fatal status.
    """

    #: Prefix of the FMI functions (``fmi2``, ``fmi3``) and its version number.
    FMI = ""
    FMI_MAJOR = 0
    #: Status names by value (fmi2OK … / fmi3OK …).
    STATUS_NAMES: tuple[str, ...] = ()
    #: The functions of the hot path (compiled stepper and Python loop) and instantiation.
    SET_REAL = DO_STEP = GET_REAL = INSTANTIATE = ""

    def __new__(cls, instance: Instance):
        if cls is Slave:
            cls = Fmi3Slave if str(instance.fmu.fmi_version).startswith("3") else Fmi2Slave
        return super().__new__(cls)

    def __init__(self, instance: Instance):
        self.instance = instance
        self.name = instance.name
        self.messages: list[tuple[int, str]] = []
        self.warnings = 0
        self.failed = self.fatal = False
        self.component = None
        fmu = instance.fmu
        try:
            self.unzip_dir = extracted_fmu(fmu.path)
        except Exception as exc:
            raise UserError(f"{fmu.path}: instance {instance.name!r}: cannot extract the FMU: "
                            f"{one_line(exc)}") from None
        try:
            with _INSTANTIATION:  # pythonfmu does not guard its static against a release
                self.fmu = self._instantiate()
                self.pythonfmu_helper_released = release_pythonfmu_helper(self.fmu.dll)
        except Exception as exc:
            raise SimulationError(f"{fmu.path}: instance {instance.name!r}: cannot load or "
                                  f"instantiate the FMU: {one_line(exc)} "
                                  f"{self.last_messages()}".strip(), instance=instance.name,
                                  function=self.INSTANTIATE,
                                  log=tuple(m for _, m in self.messages[-3:])) from None
        self.component = self.fmu.component
        self.dll = self.fmu.dll

    # ------------------------------------------------ what FMI 2.0 and 3.0 do differently

    def _instantiate(self):
        """FMPy's FMU object of this instance, instantiated (co-simulation, logging on)."""
        raise NotImplementedError

    def _set(self, var: ModelVariable, value) -> int:
        """Set one variable with the setter of its type; the status."""
        raise NotImplementedError

    def _setup_experiment(self, start_time: float, stop_time: float) -> None:
        """What comes before the parameters are set (FMI 2.0: fmi2SetupExperiment)."""

    def _enter_initialization(self, start_time: float, stop_time: float) -> int:
        """Enter initialisation mode; the status."""
        raise NotImplementedError

    def _get_reals(self, vrs: ctypes.Array, n: int, values) -> int:
        """fmi2GetReal / fmi3GetFloat64 of ``n`` values into the pointer ``values``."""
        raise NotImplementedError

    def exchange_function(self, in_vr: np.ndarray, in_buf: np.ndarray, out_vr: np.ndarray,
                          out_buf: np.ndarray) -> Exchange:
        """Set the inputs (in_buf) → doStep(t, h) → get the outputs (out_buf), statuses
        checked.

        Parameters
        ----------
        in_vr, out_vr : array of uint32
            Value references of the inputs and outputs.
        in_buf, out_buf : array of float64
            Their buffers: converted to ctypes pointers once, so they must stay allocated
            (the algorithm owns them).
        """
        raise NotImplementedError

    # ------------------------------------------------------------------------- shared

    def _log(self, status: int, message: bytes | None) -> None:
        if status == 1:
            self.warnings += 1
        if len(self.messages) < MAX_KEPT_MESSAGES:
            text = message.decode("utf-8", "replace") if message else ""
            self.messages.append((int(status), one_line(text)))

    def last_messages(self, count: int = 3) -> str:
        """The FMU's last log messages, on one line (empty if it logged nothing)."""
        if not self.messages:
            return ""
        return "FMU log: " + " | ".join(m for _, m in self.messages[-count:])

    def _error(self, text: str, function: str, status: str | None,
               time: float | None) -> SimulationError:
        at = f" at t = {time:.6g} s" if time is not None else ""
        return SimulationError(f"{self.instance.fmu.path}: instance {self.name!r}: {function}{at} "
                               f"{text}"
                               + (f". {self.last_messages()}" if self.messages else ""),
                               instance=self.name, function=function, status=status,
                               time=time, log=tuple(m for _, m in self.messages[-3:]))

    def check(self, status: int, function: str, time: float | None = None) -> None:
        """Raise a SimulationError for the discard, error and fatal statuses.

        Parameters
        ----------
        status : int
            The FMI status returned (OK 0, warning 1, discard 2, error 3, fatal 4, in FMI 2.0
            and 3.0 alike); warnings were counted by the logger.
        function : str
            The FMI function, for the message.
        time : float, optional
            Simulated time (s), for the message.
        """
        if status <= 1:
            return
        self.failed = True
        self.fatal = status == 4
        if self.fatal:
            global FATAL_IN_PROCESS
            FATAL_IN_PROCESS = True
        names = self.STATUS_NAMES
        name = names[status] if status < len(names) else str(status)
        raise self._error(f"returned {name}", function, name, time)

    def step_function(self, h: float) -> str:
        """The doStep call as messages name it: ``fmi2DoStep(h = 0.001 s)`` (h in s)."""
        return f"{self.DO_STEP}(h = {h:g} s)"

    def step_stopped(self, terminate: bool, time: float, h: float) -> None:
        """Raise the SimulationError of an FMI 3.0 step that returned OK but asked to end
        the simulation (``terminateSimulation``) or came back early (``earlyReturn``, which
        the master does not allow). The instance is not failed: it is terminated as usual.

        Parameters
        ----------
        terminate : bool
            True for terminateSimulation, False for earlyReturn.
        time, h : float
            The communication point and step (s).
        """
        what = ("asked to terminate the simulation (terminateSimulation = true)" if terminate
                else "returned early (earlyReturn = true), which the master does not allow "
                     "(earlyReturnAllowed = false)")
        raise self._error(what, self.step_function(h), None, time)

    def set_value(self, name: str, value) -> None:
        """Set one variable (parameters and start values; not for the hot path).

        Parameters
        ----------
        name : str
            Variable name.
        value : float, int, bool or str
            Its value, of the variable's type.
        """
        self.check(self._set(self.instance.variables[name], value),
                   f"setting {name} = {value!r}")

    def setup(self, start_time: float, stop_time: float) -> None:
        """The experiment's set-up, the scenario's parameters, initialisation mode.

        FMI 2.0: fmi2SetupExperiment, the parameters, fmi2EnterInitializationMode; FMI 3.0:
        the parameters (in the instantiated state), fmi3EnterInitializationMode with the
        start and stop time and no tolerance.

        Parameters
        ----------
        start_time, stop_time : float
            The experiment's interval (s).
        """
        self._setup_experiment(start_time, stop_time)
        for name, value in self.instance.parameters.items():
            self.set_value(name, value)
        self.check(self._enter_initialization(start_time, stop_time),
                   f"{self.FMI}EnterInitializationMode")

    def exit_initialization(self) -> None:
        """fmi2ExitInitializationMode / fmi3ExitInitializationMode."""
        function = f"{self.FMI}ExitInitializationMode"
        self.check(getattr(self.dll, function)(self.component), function)

    def read_reals(self, value_references: np.ndarray, out: np.ndarray) -> None:
        """fmi2GetReal / fmi3GetFloat64.

        Parameters
        ----------
        value_references : array of uint32
            What to read.
        out : array of float64
            Where the values go.
        """
        if out.size:
            self.check(self._get_reals(_uint_array(value_references), out.size,
                                       _double_pointer(out)), self.GET_REAL)

    def fmi_functions(self) -> tuple[int, int, int, int, int]:
        """The FMI version (2 or 3), the addresses of the set-Real, doStep and get-Real
        functions (fmi2SetReal, fmi2DoStep, fmi2GetReal or fmi3SetFloat64, fmi3DoStep,
        fmi3GetFloat64) and of the component, for the compiled stepper
        (quadcosim.orchestrator._speedups)."""
        dll = self.dll
        return (self.FMI_MAJOR, _address(getattr(dll, self.SET_REAL)),
                _address(getattr(dll, self.DO_STEP)), _address(getattr(dll, self.GET_REAL)),
                int(self.component))

    def free(self) -> None:
        """Terminate (unless the FMU failed) and free the instance (the extracted files and the
        library stay for the next instance of this FMU in the process)."""
        if self.component is not None:
            if not self.failed:
                getattr(self.dll, f"{self.FMI}Terminate")(self.component)
            # After the fatal status no FMI function may be called, not even FreeInstance
            # (with pythonfmu it corrupts the shared interpreter): the instance is leaked.
            # The shared library stays loaded (no FMPy freeInstance, which also unloads it):
            # a pythonfmu binary leaves objects in the shared interpreter that the garbage
            # collector visits later, and a segmentation fault follows if the library was
            # unloaded. The next instance of this FMU reuses the library and the extracted
            # folder (extracted_fmu).
            if not self.fatal:
                getattr(self.dll, f"{self.FMI}FreeInstance")(self.component)
            self.component = None


class Fmi2Slave(Slave):
    """An FMI 2.0 co-simulation instance on FMPy's ``FMU2Slave`` (see :class:`Slave`)."""

    FMI, FMI_MAJOR, STATUS_NAMES = "fmi2", 2, STATUS_NAMES
    SET_REAL, DO_STEP, GET_REAL = "fmi2SetReal", "fmi2DoStep", "fmi2GetReal"
    INSTANTIATE = "fmi2Instantiate"

    def _instantiate(self):
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        fmu = self.instance.fmu
        # The callbacks must outlive the instance: keep references on self.
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, instance_name, status, category, message: self._log(status, message))
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        slave = FMU2Slave(guid=fmu.guid, unzipDirectory=str(self.unzip_dir),
                          modelIdentifier=fmu.model_identifier, instanceName=self.name)
        slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        return slave

    def _set(self, var: ModelVariable, value) -> int:
        vr, dll, component = _uint_array([var.value_reference]), self.dll, self.component
        if var.type == "Real":
            return dll.fmi2SetReal(component, vr, 1, (ctypes.c_double * 1)(value))
        if var.type in ("Integer", "Enumeration"):
            return dll.fmi2SetInteger(component, vr, 1, (ctypes.c_int * 1)(value))
        if var.type == "Boolean":
            return dll.fmi2SetBoolean(component, vr, 1, (ctypes.c_int * 1)(value))
        return dll.fmi2SetString(component, vr, 1,
                                 (ctypes.c_char_p * 1)(str(value).encode("utf-8")))

    def _setup_experiment(self, start_time: float, stop_time: float) -> None:
        self.check(self.dll.fmi2SetupExperiment(self.component, 0, 0.0, start_time, 1,
                                                stop_time), "fmi2SetupExperiment")

    def _enter_initialization(self, start_time: float, stop_time: float) -> int:
        return self.dll.fmi2EnterInitializationMode(self.component)

    def _get_reals(self, vrs: ctypes.Array, n: int, values) -> int:
        return self.dll.fmi2GetReal(self.component, vrs, n, values)

    def exchange_function(self, in_vr: np.ndarray, in_buf: np.ndarray, out_vr: np.ndarray,
                          out_buf: np.ndarray) -> Exchange:
        """Same as :meth:`Slave.exchange_function`: fmi2SetReal(in_buf) → fmi2DoStep(t, h) →
        fmi2GetReal(out_buf)."""
        component, check, step_function = self.component, self.check, self.step_function
        set_real, do_step, get_real = (self.dll.fmi2SetReal, self.dll.fmi2DoStep,
                                       self.dll.fmi2GetReal)
        n_in, n_out = in_buf.size, out_buf.size
        in_vrs, out_vrs = _uint_array(in_vr), _uint_array(out_vr)
        in_ptr, out_ptr = _double_pointer(in_buf), _double_pointer(out_buf)

        def exchange(t: float, h: float) -> None:
            if n_in:
                status = set_real(component, in_vrs, n_in, in_ptr)
                if status:
                    check(status, "fmi2SetReal", t)
            status = do_step(component, t, h, 1)
            if status:
                check(status, step_function(h), t)
            if n_out:
                status = get_real(component, out_vrs, n_out, out_ptr)
                if status:
                    check(status, "fmi2GetReal", t)

        return exchange


#: The setter of each FMI 3.0 type and its C type (enumerations are Int64 in FMI 3.0); the
#: master's type gives it when a description has no FMI 3.0 type (a resolver's own).
FMI3_SETTERS = {
    "Float64": ("fmi3SetFloat64", ctypes.c_double), "Int8": ("fmi3SetInt8", ctypes.c_int8),
    "UInt8": ("fmi3SetUInt8", ctypes.c_uint8), "Int16": ("fmi3SetInt16", ctypes.c_int16),
    "UInt16": ("fmi3SetUInt16", ctypes.c_uint16), "Int32": ("fmi3SetInt32", ctypes.c_int32),
    "UInt32": ("fmi3SetUInt32", ctypes.c_uint32), "Int64": ("fmi3SetInt64", ctypes.c_int64),
    "UInt64": ("fmi3SetUInt64", ctypes.c_uint64),
    "Enumeration": ("fmi3SetInt64", ctypes.c_int64),
    "Boolean": ("fmi3SetBoolean", ctypes.c_bool), "String": ("fmi3SetString", ctypes.c_char_p),
}
_FMI3_DEFAULT_TYPES = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration",
                       "Boolean": "Boolean", "String": "String"}


class Fmi3Slave(Slave):
    """An FMI 3.0 co-simulation instance on FMPy's ``FMU3Slave`` (see :class:`Slave`).

    Instantiated with ``eventModeUsed`` and ``earlyReturnAllowed`` false and no intermediate
    variables: the FMU handles its events inside fmi3DoStep and always completes the step.
    After fmi3DoStep, ``eventHandlingNeeded`` (meaningless without event mode) is ignored;
    ``terminateSimulation`` or ``earlyReturn`` ends the run with a SimulationError
    (:meth:`Slave.step_stopped`).
    """

    FMI, FMI_MAJOR, STATUS_NAMES = "fmi3", 3, FMI3_STATUS_NAMES
    SET_REAL, DO_STEP, GET_REAL = "fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64"
    INSTANTIATE = "fmi3InstantiateCoSimulation"

    def _instantiate(self):
        from fmpy.fmi3 import FMU3Slave

        fmu = self.instance.fmu
        slave = FMU3Slave(guid=fmu.guid, unzipDirectory=str(self.unzip_dir),
                          modelIdentifier=fmu.model_identifier, instanceName=self.name)
        # FMPy keeps the ctypes callback on the FMU3Slave (self.fmu): it outlives the instance
        slave.instantiate(visible=False, loggingOn=True, eventModeUsed=False,
                          earlyReturnAllowed=False,
                          logMessage=lambda env, status, category, message:
                          self._log(status, message))
        return slave

    def _set(self, var: ModelVariable, value) -> int:
        function, c_type = FMI3_SETTERS[var.fmi_type or _FMI3_DEFAULT_TYPES[var.type]]
        if c_type is ctypes.c_char_p:
            value = str(value).encode("utf-8")
        return getattr(self.dll, function)(self.component, _uint_array([var.value_reference]),
                                           1, (c_type * 1)(value), 1)

    def _enter_initialization(self, start_time: float, stop_time: float) -> int:
        return self.dll.fmi3EnterInitializationMode(self.component, False, 0.0, start_time,
                                                    True, stop_time)

    def _get_reals(self, vrs: ctypes.Array, n: int, values) -> int:
        return self.dll.fmi3GetFloat64(self.component, vrs, n, values, n)

    def exchange_function(self, in_vr: np.ndarray, in_buf: np.ndarray, out_vr: np.ndarray,
                          out_buf: np.ndarray) -> Exchange:
        """Same as :meth:`Slave.exchange_function`: fmi3SetFloat64(in_buf) → fmi3DoStep(t, h)
        → fmi3GetFloat64(out_buf) (fmi3DoStep's out-arguments: :class:`Fmi3Slave`)."""
        component, check, step_function = self.component, self.check, self.step_function
        stopped = self.step_stopped
        set_real, do_step, get_real = (self.dll.fmi3SetFloat64, self.dll.fmi3DoStep,
                                       self.dll.fmi3GetFloat64)
        n_in, n_out = in_buf.size, out_buf.size
        in_vrs, out_vrs = _uint_array(in_vr), _uint_array(out_vr)
        in_ptr, out_ptr = _double_pointer(in_buf), _double_pointer(out_buf)
        event, terminate, early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
        last = ctypes.c_double()
        # made once: the out-arguments of every fmi3DoStep
        event_ptr, terminate_ptr, early_ptr, last_ptr = (
            ctypes.pointer(event), ctypes.pointer(terminate), ctypes.pointer(early),
            ctypes.pointer(last))

        def exchange(t: float, h: float) -> None:
            if n_in:
                status = set_real(component, in_vrs, n_in, in_ptr, n_in)
                if status:
                    check(status, "fmi3SetFloat64", t)
            status = do_step(component, t, h, True, event_ptr, terminate_ptr, early_ptr,
                             last_ptr)
            if status:
                check(status, step_function(h), t)
            if terminate.value or early.value:
                stopped(terminate.value, t, h)
            if n_out:
                status = get_real(component, out_vrs, n_out, out_ptr, n_out)
                if status:
                    check(status, "fmi3GetFloat64", t)

        return exchange


__all__ = ["Exchange", "FMI3_SETTERS", "FMI3_STATUS_NAMES", "Fmi2Slave", "Fmi3Slave",
           "PYTHONFMU_RELEASE", "STATUS_NAMES", "Slave", "SlaveProtocol", "extracted_fmu",
           "one_line", "release_pythonfmu_helper"]
