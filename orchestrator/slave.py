"""Slaves: the running FMU instances the algorithm steps, and the protocol they follow.

:class:`Slave` is an FMU instance on FMPy's ``FMU2Slave``: it loads and instantiates the FMU,
sets the scenario's parameters, initialises it and frees it. The hot path is a closure made
once per instance by :meth:`Slave.exchange_function`: fmi2SetReal, fmi2DoStep, fmi2GetReal
through the function pointers FMPy has loaded, with precomputed value-reference arrays and
buffers, each status checked (``FMU2Slave.doStep`` would drop it, and its wrappers build ctypes
arrays on every call). Log messages of the FMU are collected per instance so that an error
names them.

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

from .structure import Instance

#: Set once any instance in this process returned fmi2Fatal. The standard then allows no
#: further call into that FMU, and a pythonfmu FMU leaves the shared interpreter damaged after
#: the Python exception behind it: the command line ends the process without the interpreter's
#: own clean-up (which can then abort) once every result file is written (quadcosim.cli).
FATAL_IN_PROCESS = False

STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
MAX_KEPT_MESSAGES = 200

#: fmi2SetReal + fmi2DoStep + fmi2GetReal of one instance at (t, h); raises SimulationError.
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
        """fmi2GetReal.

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


class Slave:
    """An instantiated FMU of a scenario instance.

    Parameters
    ----------
    instance : Instance
        The scenario's description of the instance.
    """

    def __init__(self, instance: Instance):
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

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
        # The callbacks must outlive the instance: keep references on self.
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            self.fmu = FMU2Slave(guid=fmu.guid, unzipDirectory=str(self.unzip_dir),
                                 modelIdentifier=fmu.model_identifier,
                                 instanceName=instance.name)
            with _INSTANTIATION:  # pythonfmu does not guard its static against a release
                self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
                self.pythonfmu_helper_released = release_pythonfmu_helper(self.fmu.dll)
        except Exception as exc:
            raise SimulationError(f"{fmu.path}: instance {instance.name!r}: cannot load or "
                                  f"instantiate the FMU: {one_line(exc)} "
                                  f"{self.last_messages()}".strip(), instance=instance.name,
                                  function="fmi2Instantiate",
                                  log=tuple(m for _, m in self.messages[-3:])) from None
        self.component = self.fmu.component
        self.dll = self.fmu.dll

    def _log(self, env, instance_name, status, category, message) -> None:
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

    def check(self, status: int, function: str, time: float | None = None) -> None:
        """Raise a SimulationError for fmi2Discard, fmi2Error, fmi2Fatal.

        Parameters
        ----------
        status : int
            The FMI status returned (fmi2OK 0 … fmi2Fatal 4); warnings were counted by the
            logger.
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
        at = f" at t = {time:.6g} s" if time is not None else ""
        name = STATUS_NAMES[status] if status < len(STATUS_NAMES) else str(status)
        raise SimulationError(f"{self.instance.fmu.path}: instance {self.name!r}: {function}{at} "
                              f"returned {name}"
                              + (f". {self.last_messages()}" if self.messages else ""),
                              instance=self.name, function=function, status=name, time=time,
                              log=tuple(m for _, m in self.messages[-3:]))

    def set_value(self, name: str, value) -> None:
        """Set one variable (parameters and start values; not for the hot path).

        Parameters
        ----------
        name : str
            Variable name.
        value : float, int, bool or str
            Its value, of the variable's type.
        """
        var = self.instance.variables[name]
        vr = _uint_array([var.value_reference])
        if var.type == "Real":
            status = self.dll.fmi2SetReal(self.component, vr, 1, (ctypes.c_double * 1)(value))
        elif var.type in ("Integer", "Enumeration"):
            status = self.dll.fmi2SetInteger(self.component, vr, 1, (ctypes.c_int * 1)(value))
        elif var.type == "Boolean":
            status = self.dll.fmi2SetBoolean(self.component, vr, 1, (ctypes.c_int * 1)(value))
        else:
            status = self.dll.fmi2SetString(self.component, vr, 1,
                                            (ctypes.c_char_p * 1)(str(value).encode("utf-8")))
        self.check(status, f"setting {name} = {value!r}")

    def setup(self, start_time: float, stop_time: float) -> None:
        """setupExperiment, the scenario's parameters, enterInitializationMode.

        Parameters
        ----------
        start_time, stop_time : float
            The experiment's interval (s).
        """
        self.check(self.dll.fmi2SetupExperiment(self.component, 0, 0.0, start_time, 1,
                                                stop_time), "fmi2SetupExperiment")
        for name, value in self.instance.parameters.items():
            self.set_value(name, value)
        self.check(self.dll.fmi2EnterInitializationMode(self.component),
                   "fmi2EnterInitializationMode")

    def exit_initialization(self) -> None:
        """fmi2ExitInitializationMode."""
        self.check(self.dll.fmi2ExitInitializationMode(self.component),
                   "fmi2ExitInitializationMode")

    def read_reals(self, value_references: np.ndarray, out: np.ndarray) -> None:
        """fmi2GetReal.

        Parameters
        ----------
        value_references : array of uint32
            What to read.
        out : array of float64
            Where the values go.
        """
        if out.size:
            self.check(self.dll.fmi2GetReal(self.component, _uint_array(value_references),
                                            out.size, _double_pointer(out)), "fmi2GetReal")

    def exchange_function(self, in_vr: np.ndarray, in_buf: np.ndarray, out_vr: np.ndarray,
                          out_buf: np.ndarray) -> Exchange:
        """fmi2SetReal(in_buf) → fmi2DoStep(t, h) → fmi2GetReal(out_buf), statuses checked.

        Parameters
        ----------
        in_vr, out_vr : array of uint32
            Value references of the inputs and outputs.
        in_buf, out_buf : array of float64
            Their buffers: converted to ctypes pointers once, so they must stay allocated
            (the algorithm owns them).
        """
        component, check = self.component, self.check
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
                check(status, f"fmi2DoStep(h = {h:g} s)", t)
            if n_out:
                status = get_real(component, out_vrs, n_out, out_ptr)
                if status:
                    check(status, "fmi2GetReal", t)

        return exchange

    def fmi_functions(self) -> tuple[int, int, int, int]:
        """Addresses of fmi2SetReal, fmi2DoStep, fmi2GetReal and of the component, for the
        compiled stepper (quadcosim.orchestrator._speedups)."""
        address = lambda f: ctypes.cast(f, ctypes.c_void_p).value  # noqa: E731
        return (address(self.dll.fmi2SetReal), address(self.dll.fmi2DoStep),
                address(self.dll.fmi2GetReal), int(self.component))

    def free(self) -> None:
        """Terminate (unless the FMU failed) and free the instance (the extracted files and the
        library stay for the next instance of this FMU in the process)."""
        if self.component is not None:
            if not self.failed:
                self.dll.fmi2Terminate(self.component)
            # After fmi2Fatal no FMI function may be called, not even fmi2FreeInstance
            # (with pythonfmu it corrupts the shared interpreter): the instance is leaked.
            # The shared library stays loaded (no FMU2Slave.freeInstance, which also
            # unloads it): a pythonfmu binary leaves objects in the shared interpreter that
            # the garbage collector visits later, and a segmentation fault follows if the
            # library was unloaded. The next instance of this FMU reuses the library and the
            # extracted folder (extracted_fmu).
            if not self.fatal:
                self.dll.fmi2FreeInstance(self.component)
            self.component = None


__all__ = ["Exchange", "PYTHONFMU_RELEASE", "STATUS_NAMES", "Slave", "SlaveProtocol",
           "extracted_fmu", "one_line", "release_pythonfmu_helper"]
