"""Compiled twins of the plant and the H∞ controller: the C kernels, loaded with ctypes.

``models/native/quadrotor_kernels.c`` is the arithmetic of :mod:`.plant` (with
:mod:`.rigid_body`) and :mod:`.hinf`, operation for operation, compiled with
``-O2 -ffp-contract=off`` and libm's sin and cos: it gives the same bits as the Python models,
which stay the readable reference (tested over whole runs, docs/performance.md).
:class:`CompiledPlant` and :class:`CompiledHinf` are those models with their state in the
kernels' structures and their steps in C; everything else (construction, checks, the API) is
the Python classes'. ``models/native/wind_kernel.c`` (with its header ``wind_kernel.h``, which
the native FMUs share) is :mod:`.wind` likewise, its construction and seeded random stream
included: :class:`CompiledWind`. ``models/native/esspc_kernel.c`` and
``trajectory_kernel.c`` (header ``quadcosim_kernels.h``) are :mod:`.esspc` and
:mod:`.trajectories`, the horizon problems' construction included: :class:`CompiledESSPC`,
:class:`CompiledTrajectory`.

Where the library comes from: ``pip install`` builds it as ``_kernels<EXT_SUFFIX>`` beside
this file (a setuptools extension of pyproject.toml, plain C without the Python API), and
the FMU build compiles the same source into each FMU's copy of ``models/``. Without it —
not built, no C compiler at install — the models fall back to Python, with the same results,
only slower. ``QUADCOSIM_KERNELS=python`` in the environment asks for the pure-Python models
everywhere (in-process and inside the FMUs), ``QUADCOSIM_KERNELS=compiled`` requires the
kernels (a ParameterError when they cannot be loaded).

This module needs the standard library (ctypes) and numpy only, as models/ does.
"""

from __future__ import annotations

import ctypes
import math
import operator
import os
import sysconfig
import weakref
from functools import cache
from pathlib import Path

import numpy as np

from . import esspc
from .esspc import DisturbanceObserver, ESSPCController, ESSPCOutput
from .hinf import HinfAttitudeController
from .parameters import ESSPCParameters, ParameterError
from .plant import QuadrotorPlant, RotorAllocation, RotorMixer
from .trajectories import FigureEight, Helix, Hover, Trajectory, TrajectoryPoint, Waypoints
from .wind import WindModel, WindParameters

#: The environment variable that chooses the implementation: ``python``, ``compiled`` or
#: ``auto`` (the default: compiled when the library is there).
ENVIRONMENT_VARIABLE = "QUADCOSIM_KERNELS"
#: The library's file, beside this module (the same name in an FMU's bundle).
LIBRARY = Path(__file__).with_name("_kernels" + (sysconfig.get_config_var("EXT_SUFFIX")
                                                  or ".so"))
#: The C source it is compiled from (fmus/build.py compiles it for the FMUs).
SOURCE = Path(__file__).with_name("native") / "quadrotor_kernels.c"
#: How the library is compiled (pyproject.toml's extra-compile-args, fmus/build.py): the
#: floats of the Python models need no contraction into fused multiply-adds, no fast-math,
#: and libm's sin and cos called as Python calls them (never merged into sincos).
COMPILE_FLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math", "-fno-builtin-sin",
                 "-fno-builtin-cos")
#: Must equal QC_ABI_VERSION of the source: the structures below mirror the C ones.
ABI_VERSION = 1
#: Must equal QC_WIND_ABI_VERSION of wind_kernel.h (the wind kernel's own version, so that
#: it and quadrotor_kernels.c's QC_ABI_VERSION are bumped independently).
WIND_ABI_VERSION = 1
#: Must equal QC_ESSPC_ABI_VERSION of quadcosim_kernels.h (the E-SSPC and trajectory
#: kernels' own version, bumped independently like the wind's).
ESSPC_ABI_VERSION = 1
#: The header of the E-SSPC and trajectory kernels, which the structures below mirror.
ESSPC_HEADER = Path(__file__).with_name("native") / "quadcosim_kernels.h"
#: Columns of one in-process row without wind (qc_closed_loop_run's ROW).
LOOP_ROW = 32

class PlantStruct(ctypes.Structure):
    """ctypes mirror of ``qc_plant`` (quadrotor_kernels.c)."""

    _fields_ = [(n, ctypes.c_double) for n in
                ("m", "g", "Ixx", "Iyy", "Izz", "internal_step", "l", "yaw_coefficient",
                 "thrust_min", "thrust_max")] + [
        ("efficiency", ctypes.c_double * 4), ("state", ctypes.c_double * 12),
        ("time", ctypes.c_double), ("thrusts", ctypes.c_double * 4),
        ("applied_U1", ctypes.c_double), ("body_torque", ctypes.c_double * 3),
        ("rotor_mode", ctypes.c_int), ("saturated", ctypes.c_int)]


class HinfStruct(ctypes.Structure):
    """ctypes mirror of ``qc_hinf`` (quadrotor_kernels.c)."""

    _fields_ = [(n, ctypes.c_double) for n in
                ("Ixx", "Iyy", "Izz", "kd", "ki", "r_inv", "step", "omega2", "damping")] + [
        ("phi", ctypes.c_double * 4), ("gamma", ctypes.c_double * 2),
        ("tau_max", ctypes.c_double * 3)] + [
        (n, ctypes.c_double * 3) for n in ("eta_d", "deta_d", "integral", "last_eta_d",
                                           "last_deta_d", "last_dd")] + [
        (n, ctypes.c_int) for n in ("torque_limits", "anti_windup", "initialised", "unused")]


class WindStruct(ctypes.Structure):
    """ctypes mirror of ``qc_wind`` (wind_kernel.h)."""

    _fields_ = [(n, ctypes.c_double * 3) for n in ("mean", "sigma", "scale_length")] + [
        (n, ctypes.c_double) for n in ("airspeed", "gust_start", "gust_duration")] + [
        ("gust_amplitude", ctypes.c_double * 3), ("air_density", ctypes.c_double),
        ("drag_area", ctypes.c_double * 3), ("linear_drag", ctypes.c_double * 3),
        ("step", ctypes.c_double)] + [
        (n, ctypes.c_double * 4 * 3) for n in ("phi", "sq", "sp")] + [
        ("c", ctypes.c_double * 2 * 3), ("axes", ctypes.c_double * 3 * 3)] + [
        (n, ctypes.c_uint64 * 2) for n in ("seed_state", "seed_inc")] + [
        ("x", ctypes.c_double * 2 * 3)] + [
        (n, ctypes.c_uint64 * 2) for n in ("rng_state", "rng_inc")] + [
        ("order", ctypes.c_int * 3), ("unused", ctypes.c_int)]


class TrajectoryStruct(ctypes.Structure):
    """ctypes mirror of ``qc_trajectory`` (quadcosim_kernels.h)."""

    _fields_ = [("kind", ctypes.c_int), ("n", ctypes.c_int)] + [
        (n, ctypes.c_double) for n in ("radius", "omega", "z0", "climb_rate", "yaw",
                                       "center_x", "center_y")] + [
        (n, ctypes.c_void_p) for n in ("times", "positions", "yaw_values",
                                       "second_derivatives")] + [
        ("error", ctypes.c_int), ("unused", ctypes.c_int)]


class TrajectoryPointStruct(ctypes.Structure):
    """ctypes mirror of ``qc_trajectory_point`` (quadcosim_kernels.h)."""

    _fields_ = [(n, ctypes.c_double * 3) for n in ("position", "velocity", "acceleration")] + [
        ("yaw", ctypes.c_double)]


class HorizonStruct(ctypes.Structure):
    """ctypes mirror of ``qc_horizon`` (quadcosim_kernels.h)."""

    _fields_ = [(n, ctypes.c_int) for n in ("n", "p", "N2", "Nu", "k", "unused")] + [
        (n, ctypes.c_void_p) for n in ("M", "F", "r")]


class ESSPCStruct(ctypes.Structure):
    """ctypes mirror of ``qc_esspc`` (quadcosim_kernels.h)."""

    _fields_ = [(n, ctypes.c_double) for n in ("T", "m", "g", "max_tilt", "U1_min", "U1_max",
                                               "lead", "tau")] + [
        ("Qz", ctypes.c_double * 2), ("Rz", ctypes.c_double), ("Qxy", ctypes.c_double * 4),
        ("Rxy", ctypes.c_double * 2)] + [
        (n, ctypes.c_int) for n in ("N2_z", "Nu_z", "N2_xy", "Nu_xy", "constrained",
                                    "observer")] + [
        ("estimate", ctypes.c_double * 3), ("last_t", ctypes.c_double),
        ("last_v", ctypes.c_double * 3), ("last_U1", ctypes.c_double),
        ("last_a", ctypes.c_double * 3), ("has_last", ctypes.c_int), ("held", ctypes.c_int),
        ("trajectory", TrajectoryStruct), ("height", HorizonStruct), ("xy", HorizonStruct)] + [
        (n, ctypes.c_void_p) for n in ("work", "qp", "qp_context")] + [
        ("qp_status", ctypes.c_int), ("unused", ctypes.c_int)]


def _declare(lib: ctypes.CDLL) -> None:
    # every pointer as c_void_p, passed as an int address: the cheapest ctypes conversion
    pointer, double, long = ctypes.c_void_p, ctypes.c_double, ctypes.c_long
    signatures = {
        "qc_abi_version": (ctypes.c_int, []),
        "qc_plant_size": (ctypes.c_size_t, []),
        "qc_hinf_size": (ctypes.c_size_t, []),
        "qc_plant_step": (ctypes.c_int, [pointer, double, pointer]),
        "qc_plant_step_io": (ctypes.c_int, [pointer, double, pointer, pointer, pointer]),
        "qc_hinf_compute": (None, [pointer, pointer, pointer]),
        "qc_hinf_compute_io": (ctypes.c_int, [pointer, pointer, pointer]),
        "qc_closed_loop_run": (ctypes.c_int, [pointer, pointer, pointer, pointer, long, long,
                                              double, pointer, pointer]),
        # wind_kernel.c
        "qc_wind_abi_version": (ctypes.c_int, []),
        "qc_wind_size": (ctypes.c_size_t, []),
        "qc_pcg64_seed": (None, [pointer, ctypes.c_size_t, pointer, pointer]),
        "qc_pcg64_raw": (None, [pointer, pointer, pointer, ctypes.c_size_t]),
        "qc_hypot": (double, [double, double]),
        "qc_wind_check": (ctypes.c_char_p, [pointer, pointer]),
        "qc_wind_seed": (None, [pointer, pointer, ctypes.c_size_t]),
        "qc_wind_build": (ctypes.c_int, [pointer]),
        "qc_wind_reset": (None, [pointer]),
        "qc_wind_init": (ctypes.c_int, [pointer, pointer, ctypes.c_size_t]),
        "qc_wind_turbulence": (None, [pointer, pointer]),
        "qc_wind_sample": (None, [pointer, double, pointer, pointer]),
        "qc_wind_sample_io": (ctypes.c_int, [pointer, double, pointer, pointer]),
        # esspc_kernel.c, trajectory_kernel.c
        "qc_esspc_abi_version": (ctypes.c_int, []),
        "qc_esspc_size": (ctypes.c_size_t, []),
        "qc_trajectory_size": (ctypes.c_size_t, []),
        "qc_horizon_size": (ctypes.c_size_t, []),
        "qc_esspc_has_daqp": (ctypes.c_int, []),
        "qc_esspc_init": (ctypes.c_int, [pointer]),
        "qc_esspc_free": (None, [pointer]),
        "qc_esspc_compute": (ctypes.c_int, [pointer, double, pointer, pointer]),
        "qc_esspc_compute_io": (ctypes.c_int, [pointer, double, pointer, pointer]),
        "qc_trajectory_evaluate": (None, [pointer, double, pointer]),
        "qc_trajectory_positions": (None, [pointer, ctypes.c_size_t, pointer, pointer]),
        "qc_spline_second_derivatives": (None, [ctypes.c_int, pointer, pointer, pointer,
                                                pointer]),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = restype, argtypes


@cache
def _load() -> tuple[ctypes.PyDLL | None, str]:
    if not LIBRARY.is_file():
        return None, f"{LIBRARY} is missing (reinstall quadcosim with a C compiler present)"
    try:
        # PyDLL: called with the GIL held; the kernels are short and never call back, and
        # releasing and retaking the GIL around each call (CDLL) costs more than they do
        lib = ctypes.PyDLL(str(LIBRARY))
        _declare(lib)
    except (OSError, AttributeError) as exc:
        return None, f"{LIBRARY} cannot be loaded: {exc}"
    found = (lib.qc_abi_version(), lib.qc_plant_size(), lib.qc_hinf_size(),
             lib.qc_wind_abi_version(), lib.qc_wind_size(),
             lib.qc_esspc_abi_version(), lib.qc_esspc_size(), lib.qc_trajectory_size(),
             lib.qc_horizon_size())
    wanted = (ABI_VERSION, ctypes.sizeof(PlantStruct), ctypes.sizeof(HinfStruct),
              WIND_ABI_VERSION, ctypes.sizeof(WindStruct),
              ESSPC_ABI_VERSION, ctypes.sizeof(ESSPCStruct), ctypes.sizeof(TrajectoryStruct),
              ctypes.sizeof(HorizonStruct))
    if found != wanted:
        return None, (f"{LIBRARY} was built from another version of {SOURCE.name} "
                      f"(ABI, structure sizes {found}, expected {wanted}): reinstall quadcosim")
    return lib, f"compiled kernels from {LIBRARY}"


def library() -> ctypes.PyDLL | None:
    """The loaded kernel library, or None when it is absent or unusable (:func:`status`)."""
    return _load()[0]


def status() -> str:
    """Which library is used, or why there is none (one line)."""
    return _load()[1]


def use_compiled(compiled: bool | None = None) -> bool:
    """Whether a model is built on the kernels.

    Parameters
    ----------
    compiled : bool or None
        True requires the kernels, False asks for pure Python; None follows
        ``QUADCOSIM_KERNELS`` (``python``, ``compiled``, ``auto``), by default the kernels
        when the library is there.

    Raises
    ------
    ParameterError
        The kernels are required but cannot be loaded, or the variable has another value.
    """
    if compiled is None:
        choice = os.environ.get(ENVIRONMENT_VARIABLE, "auto").strip().lower() or "auto"
        if choice not in ("auto", "python", "compiled"):
            raise ParameterError(f"environment variable {ENVIRONMENT_VARIABLE} must be "
                                 f"'auto', 'python' or 'compiled', got {choice!r}")
        if choice == "python":
            return False
        if choice == "auto":
            return library() is not None
    elif not compiled:
        return False
    if library() is None:
        raise ParameterError(f"the compiled kernels are required but unavailable: {status()}")
    return True


def quadrotor_plant(*args, compiled: bool | None = None, **kwargs) -> QuadrotorPlant:
    """A :class:`~.plant.QuadrotorPlant`, on the kernels as :func:`use_compiled` decides.

    Parameters
    ----------
    *args, **kwargs
        QuadrotorPlant's parameters.
    compiled : bool or None
        See :func:`use_compiled`.
    """
    cls = CompiledPlant if use_compiled(compiled) else QuadrotorPlant
    return cls(*args, **kwargs)


def hinf_controller(*args, compiled: bool | None = None, **kwargs) -> HinfAttitudeController:
    """A :class:`~.hinf.HinfAttitudeController`, on the kernels as :func:`use_compiled`
    decides.

    Parameters
    ----------
    *args, **kwargs
        HinfAttitudeController's parameters.
    compiled : bool or None
        See :func:`use_compiled`.
    """
    cls = CompiledHinf if use_compiled(compiled) else HinfAttitudeController
    return cls(*args, **kwargs)


class CompiledPlant(QuadrotorPlant):
    """:class:`~.plant.QuadrotorPlant` with its state and RK4 step in ``qc_plant`` (same
    parameters, same bits). ``state``, ``time``, ``mixer`` and ``last_allocation`` read and
    write the structure.

    Parameters
    ----------
    *args, **kwargs
        QuadrotorPlant's parameters (``params``, ``initial_state``, ``internal_step``,
        ``rotor_limits``, ``rotor_efficiency``), checked by its constructor.
    """

    def __init__(self, *args, **kwargs):
        self._lib = library()
        self._c = PlantStruct()
        self._state = self._c.state  # a view of the structure's array, made once
        self._allocated = False
        self._inputs = (ctypes.c_double * 10)()
        super().__init__(*args, **kwargs)
        c, p = self._c, self.params
        c.m, c.g, c.Ixx, c.Iyy, c.Izz = p.m, p.g, p.Ixx, p.Iyy, p.Izz
        c.internal_step = self.internal_step
        self._step = self._lib.qc_plant_step
        self._address = ctypes.addressof(c)
        self._inputs_address = ctypes.addressof(self._inputs)

    @property
    def state(self) -> tuple[float, ...]:
        """The 12 states (m, m/s, rad, rad/s; module docstring of :mod:`.plant`), a copy of
        the structure's array; assigning 12 floats writes it."""
        return tuple(self._state[:])

    @state.setter
    def state(self, value) -> None:
        self._state[:] = tuple(value)

    @property
    def time(self) -> float:
        """Simulated time of the plant (s), the structure's: :meth:`step` advances it by h."""
        return self._c.time

    @time.setter
    def time(self, value: float) -> None:
        self._c.time = value

    @property
    def mixer(self) -> RotorMixer | None:
        """The rotor mixer of the rotor-level mode, or None (mode off). Assigning one copies
        its arm length (m), thrust limits (N), yaw coefficient (m) and efficiencies into the
        structure and switches the structure's rotor mode with it."""
        return self._mixer

    @mixer.setter
    def mixer(self, mixer: RotorMixer | None) -> None:
        self._mixer = mixer
        c = self._c
        c.rotor_mode = mixer is not None
        if mixer is not None:
            c.l, c.yaw_coefficient = mixer.arm_length, mixer.limits.yaw_coefficient
            c.thrust_min, c.thrust_max = mixer.limits.thrust_min, mixer.limits.thrust_max
            c.efficiency[:] = mixer.efficiency

    @property
    def last_allocation(self) -> RotorAllocation | None:
        """The rotor allocation of the last step in rotor mode, built from the structure's
        thrusts (N), saturation flag, applied U1 (N) and body moment (N·m); None before the
        first such step."""
        if not self._allocated:
            return None
        c = self._c
        return RotorAllocation(tuple(c.thrusts[:]), bool(c.saturated), c.applied_U1,
                               tuple(c.body_torque[:]))

    @last_allocation.setter
    def last_allocation(self, value: RotorAllocation | None) -> None:
        self._allocated = value is not None
        if value is not None:
            c = self._c
            c.thrusts[:], c.saturated, c.applied_U1 = value.thrusts, value.saturated, value.U1
            c.body_torque[:] = value.body_torque

    def step(self, h, U1, tau, dist_force=(0.0, 0.0, 0.0), dist_torque=(0.0, 0.0, 0.0)):
        """Same as :meth:`QuadrotorPlant.step <.plant.QuadrotorPlant.step>`, in C."""
        self._inputs[:] = (U1, *tau, *dist_force, *dist_torque)
        if self._step(self._address, h, self._inputs_address):
            # an unusual h (NaN, absurd sub-step counts): Python raises or runs what it does
            return super().step(h, U1, tau, dist_force, dist_torque)
        self._allocated = self._allocated or self._c.rotor_mode
        return tuple(self._state[:])

    def io_stepper(self, values, inputs: int, outputs: int, thrusts: int):
        """Same as :meth:`QuadrotorPlant.io_stepper <.plant.QuadrotorPlant.io_stepper>`, one C
        call on the buffer's memory."""
        python = super().io_stepper(values, inputs, outputs, thrusts)
        step, ref, base = self._lib.qc_plant_step_io, self._address, ctypes.addressof(values)
        size = ctypes.sizeof(ctypes.c_double)
        at_in, at_out, at_thrusts = (base + size * inputs, base + size * outputs,
                                     base + size * thrusts)
        if self._c.rotor_mode:
            def advance(h: float) -> bool:
                status = step(ref, h, at_in, at_out, at_thrusts)
                if status < 0:
                    return python(h)
                self._allocated = True
                return status == 0
        else:  # no allocation to note: as short as the call can be
            def advance(h: float) -> bool:
                status = step(ref, h, at_in, at_out, at_thrusts)
                return status == 0 if status >= 0 else python(h)

        return advance


class CompiledHinf(HinfAttitudeController):
    """:class:`~.hinf.HinfAttitudeController` with its state and law in ``qc_hinf`` (same
    parameters, same bits). ``initialised``, ``eta_d``, ``deta_d``, ``integral`` and
    ``last_reference`` read and write the structure (the lists they return are copies).

    Parameters
    ----------
    params : HinfParameters
        Weights, nominal inertia, reference filter and torque limits.
    step : float
        Sample time at which :meth:`compute` is called (s).
    """

    def __init__(self, params, step):
        self._lib = library()
        self._c = HinfStruct()
        self._in = (ctypes.c_double * 9)()
        self._tau = (ctypes.c_double * 3)()
        super().__init__(params, step)
        c, p, f = self._c, self.params, self.filter
        c.Ixx, c.Iyy, c.Izz = p.Ixx, p.Iyy, p.Izz
        # the constants as the Python law computes them (hinf.control_torque, ReferenceFilter)
        c.kd, c.ki, c.r_inv, c.step = p.kd, p.ki, 1.0 / p.wu**2, self.step
        c.omega2, c.damping = f.omega**2, 2.0 * f.zeta * f.omega
        (a, b), (cc, d) = f._phi
        c.phi[:] = (a, b, cc, d)
        c.gamma[:] = f._gamma
        c.torque_limits, c.anti_windup = bool(p.torque_limits), bool(p.anti_windup)
        c.tau_max[:] = tuple(p.tau_max)
        self._compute = self._lib.qc_hinf_compute
        self._address = ctypes.addressof(c)
        self._in_address, self._tau_address = (ctypes.addressof(self._in),
                                                ctypes.addressof(self._tau))

    def _vector(name, doc):  # a property factory, used in the class body only
        return property(lambda self: getattr(self._c, name)[:],
                        lambda self, value: getattr(self._c, name).__setitem__(
                            slice(0, 3), tuple(value)), doc=doc)

    eta_d = _vector("eta_d", "Reference-filter output η_d per axis (rad), a list of 3 floats "
                    "copied from the structure; assigning 3 floats writes them.")
    deta_d = _vector("deta_d", "Its rate η̇_d per axis (rad/s), read and written like "
                     ":attr:`eta_d`.")
    integral = _vector("integral", "Error integral ∫e dt per axis (rad·s), read and written "
                       "like :attr:`eta_d`.")
    del _vector

    @property
    def initialised(self) -> bool:
        """Whether the reference filter has started at a measured attitude (set by the first
        :meth:`compute`), the structure's flag."""
        return bool(self._c.initialised)

    @initialised.setter
    def initialised(self, value: bool) -> None:
        self._c.initialised = bool(value)

    @property
    def last_reference(self) -> tuple:
        """(η_d, η̇_d, η̈_d) that the last :meth:`compute` tracked, 3 floats each (rad, rad/s,
        rad/s²), from the structure."""
        c = self._c
        return (tuple(c.last_eta_d[:]), tuple(c.last_deta_d[:]), tuple(c.last_dd[:]))

    @last_reference.setter
    def last_reference(self, value) -> None:
        c = self._c
        c.last_eta_d[:], c.last_deta_d[:], c.last_dd[:] = (tuple(v) for v in value)

    def compute(self, ref, eta, deta):
        """Same as :meth:`HinfAttitudeController.compute <.hinf.HinfAttitudeController.compute>`,
        in C."""
        self._in[:] = (*ref, *eta, *deta)
        self._compute(self._address, self._in_address, self._tau_address)
        return tuple(self._tau[:])

    def io_stepper(self, values, inputs: int, outputs: int):
        """Same as :meth:`HinfAttitudeController.io_stepper
        <.hinf.HinfAttitudeController.io_stepper>`, one C call on the buffer's memory."""
        compute, ref, base = (self._lib.qc_hinf_compute_io, self._address,
                              ctypes.addressof(values))
        size = ctypes.sizeof(ctypes.c_double)
        at_in, at_out = base + size * inputs, base + size * outputs
        return lambda: compute(ref, at_in, at_out) == 0


def substeps_usable(h: float, internal_step: float) -> bool:
    """Whether ``qc_plant_step`` takes the step h itself (it hands NaN and absurd sub-step
    counts back to Python, which raises or runs what it does).

    Parameters
    ----------
    h : float
        The step the plant is asked to take (s).
    internal_step : float
        The plant's largest RK4 sub-step (s).

    Returns
    -------
    bool
        True when ceil(h / internal_step − 1e-9), the number of sub-steps, is a number ≤ 1e15.
    """
    steps = math.ceil(h / internal_step - 1e-9) if math.isfinite(h / internal_step) else None
    return steps is not None and steps <= 1e15


def closed_loop_run(plant: CompiledPlant, hinf: CompiledHinf, mpc, disturbance, k0: int, n: int,
                    h: float, rows, tau) -> None:
    """Base steps k0 … k0 + n − 1 of the in-process loop (models/closed_loop.py) in C.

    Parameters
    ----------
    plant, hinf : CompiledPlant, CompiledHinf
        The loop's models (advanced).
    mpc : ctypes array of 7 floats
        The E-SSPC's held outputs (U1, φ_ref, θ_ref, ψ_ref, x_ref, y_ref, z_ref).
    disturbance : ctypes array of 6 floats
        The held disturbance forces (N) and moments (N·m).
    k0, n : int
        First step and number of steps.
    h : float
        Base step (s); :func:`substeps_usable` for the plant's internal step.
    rows : ndarray, C-contiguous float64 of shape (≥ n, LOOP_ROW)
        Where the rows of the steps go.
    tau : ctypes array of 3 floats
        Receives the moments of the last step (N·m).
    """
    status = library().qc_closed_loop_run(plant._address, hinf._address, ctypes.addressof(mpc),
                                          ctypes.addressof(disturbance), k0, n, h,
                                          rows.ctypes.data, ctypes.addressof(tau))
    if status:  # pragma: no cover - excluded by substeps_usable
        raise RuntimeError(f"qc_closed_loop_run returned {status}")


def wind_model(params: WindParameters, step: float,
               compiled: bool | None = None) -> WindModel:
    """A :class:`~.wind.WindModel`, on the kernels as :func:`use_compiled` decides.

    Parameters
    ----------
    params : WindParameters
        The wind.
    step : float
        Sample step h (s).
    compiled : bool or None
        See :func:`use_compiled`.
    """
    cls = CompiledWind if use_compiled(compiled) else WindModel
    return cls(params, step)


def _seed_words(seed: int):
    """The 32-bit words of an integer seed ≥ 0, least significant first (0 is one word 0), as
    numpy's SeedSequence takes it apart."""
    words = [seed & 0xFFFFFFFF]
    seed >>= 32
    while seed:
        words.append(seed & 0xFFFFFFFF)
        seed >>= 32
    return (ctypes.c_uint32 * len(words))(*words)


def _halves(value) -> tuple[int, int]:
    """A 128-bit integer as its (high, low) 64-bit words; OverflowError outside [0, 2¹²⁸), as
    numpy's PCG64 state setter raises."""
    high, low = divmod(operator.index(value), 1 << 64)
    if not 0 <= high < 1 << 64:
        raise OverflowError(f"PCG64 state word {value!r} is out of range")
    return high, low


class CompiledWind(WindModel):
    """:class:`~.wind.WindModel` with its filters, state and random stream in ``qc_wind``
    (same parameters, same bits). The construction is C too (numpy's SeedSequence, the
    filters' exact discretisation); where the Python construction would raise or build
    filters that are not finite, it is run instead and its filters copied into the structure
    (so it raises, or samples, exactly as the Python model). ``states`` reads and writes the
    structure; :meth:`get_state` and :meth:`set_state` exchange the Python model's format.

    Parameters
    ----------
    params : WindParameters
        The wind (checked as WindModel checks it).
    step : float
        Sample step h (s).
    """

    def __init__(self, params: WindParameters, step: float):
        lib = self._lib = library()
        c = self._c = WindStruct()
        self._address = ctypes.addressof(c)
        # WindModel's checks, with its messages
        self.params = params.validate()
        if not (math.isfinite(step) and step > 0.0):
            raise ParameterError(f"parameter 'sample_time' must be a finite number > 0, "
                                 f"got {step!r}")
        self.step = step
        p = params
        c.mean[:], c.sigma[:], c.scale_length[:] = p.mean, p.sigma, p.scale_length
        c.airspeed, c.gust_start, c.gust_duration = p.airspeed, p.gust_start, p.gust_duration
        c.gust_amplitude[:], c.air_density, c.step = p.gust_amplitude, p.air_density, step
        c.drag_area[:], c.linear_drag[:] = p.drag_area, p.linear_drag
        words = _seed_words(p.seed)
        lib.qc_wind_seed(self._address, ctypes.addressof(words), len(words))
        if lib.qc_wind_build(self._address):
            python = WindModel(params, step)  # raises what the Python raises, or builds
            self._copy_filters(python._filters, python._axes)
        self._velocity, self._out = (ctypes.c_double * 3)(), (ctypes.c_double * 9)()
        self._sample = lib.qc_wind_sample
        self._velocity_address, self._out_address = (ctypes.addressof(self._velocity),
                                                      ctypes.addressof(self._out))
        self.reset()

    def _copy_filters(self, filters, axes) -> None:
        c = self._c
        for i, (phi, S_Q, S_P, C) in enumerate(filters):
            n = c.order[i] = len(phi)
            c.phi[i][:n * n] = [float(v) for row in phi for v in row]
            c.sq[i][:n * n] = [float(v) for row in S_Q for v in row]
            c.sp[i][:n * n] = [float(v) for row in S_P for v in row]
            c.c[i][:n] = [float(v) for v in C[0]]
        for i in range(3):
            c.axes[i][:] = axes[i]

    @property
    def _filters(self) -> list:
        c = self._c
        return [(np.array(c.phi[i][:n * n]).reshape(n, n), np.array(c.sq[i][:n * n]).reshape(n, n),
                 np.array(c.sp[i][:n * n]).reshape(n, n), np.array([c.c[i][:n]]))
                for i, n in enumerate(c.order)]

    @property
    def _axes(self) -> tuple:
        return tuple(tuple(row[:]) for row in self._c.axes)

    @property
    def states(self) -> list:
        """The u, v and w filters' states (1, 2 and 2 floats: u_g in m/s; for v and w the
        coordinates of the controllable canonical form, whose output C x is the gust in
        m/s), numpy arrays copied from the structure; assigning three sequences writes
        them."""
        c = self._c
        return [np.array(c.x[i][:n]) for i, n in enumerate(c.order)]

    @states.setter
    def states(self, value) -> None:
        vectors = [[float(v) for v in x] for x in value]
        if [len(x) for x in vectors] != list(self._c.order):
            raise ValueError(f"the wind filters' states have {list(self._c.order)} values, "
                             f"got {[len(x) for x in vectors]}")
        for i, x in enumerate(vectors):
            self._c.x[i][:len(x)] = x

    def reset(self) -> None:
        """Same as :meth:`WindModel.reset <.wind.WindModel.reset>`, in C."""
        self._lib.qc_wind_reset(self._address)
        self._extra = (0, 0)  # numpy's has_uint32 and uinteger, which random_raw never uses

    def turbulence(self) -> tuple[float, float, float]:
        """Same as :meth:`WindModel.turbulence <.wind.WindModel.turbulence>`, in C."""
        self._lib.qc_wind_turbulence(self._address, self._out_address)
        return tuple(self._out[:3])

    def sample(self, t: float, velocity) -> dict:
        """Same as :meth:`WindModel.sample <.wind.WindModel.sample>`, in C."""
        self._velocity[:] = velocity[:3]
        self._sample(self._address, t, self._velocity_address, self._out_address)
        out = self._out[:]
        return {"wind": tuple(out[3:6]), "force": tuple(out[:3]), "turbulence": tuple(out[6:])}

    def io_sampler(self, values, inputs: int, outputs: int):
        """The wind FMU's sample as one C call on its buffer of Real values.

        Parameters
        ----------
        values : ctypes array of doubles
            The FMU's Real values.
        inputs : int
            Index of the vehicle velocity vx, vy, vz (m/s) in ``values``.
        outputs : int
            Index of the 6 outputs: the drag force (N), then the wind (m/s).

        Returns
        -------
        callable
            ``advance(t)``: samples at t (s), writes the outputs and returns True; returns
            False, writing nothing, when a value is not finite (the state advanced, as the
            Python model's does).
        """
        sample, ref, base = self._lib.qc_wind_sample_io, self._address, ctypes.addressof(values)
        size = ctypes.sizeof(ctypes.c_double)
        at_in, at_out = base + size * inputs, base + size * outputs
        return lambda t: sample(ref, t, at_in, at_out) == 0

    def get_state(self) -> dict:
        """Same as :meth:`WindModel.get_state <.wind.WindModel.get_state>`: the same data."""
        c = self._c
        has_uint32, uinteger = self._extra
        return {"states": [c.x[i][:n] for i, n in enumerate(c.order)],
                "random": {"bit_generator": "PCG64",
                           "state": {"state": c.rng_state[0] << 64 | c.rng_state[1],
                                     "inc": c.rng_inc[0] << 64 | c.rng_inc[1]},
                           "has_uint32": has_uint32, "uinteger": uinteger}}

    def set_state(self, state: dict) -> None:
        """Same as :meth:`WindModel.set_state <.wind.WindModel.set_state>`; nothing changes
        when the state is refused (TypeError, ValueError, OverflowError, KeyError).

        Parameters
        ----------
        state : dict
            What :meth:`get_state` returns (or WindModel's).
        """
        vectors = [[float(v) for v in x] for x in state["states"]]
        if [len(x) for x in vectors] != list(self._c.order):
            raise ValueError(f"the wind filters' states have {list(self._c.order)} values, "
                             f"got {[len(x) for x in vectors]}")
        random = state["random"]
        if not isinstance(random, dict):
            raise TypeError("state must be a dict")
        if random.get("bit_generator", "") != "PCG64":
            raise ValueError("state must be for a PCG64 RNG")
        words = (*_halves(random["state"]["state"]), *_halves(random["state"]["inc"]))
        extra = (operator.index(random["has_uint32"]), operator.index(random["uinteger"]))
        self.states = vectors
        c = self._c
        c.rng_state[:], c.rng_inc[:] = words[:2], words[2:]
        self._extra = extra


#: The trajectory classes whose evaluation the kernels have (exactly these types: a subclass
#: may evaluate otherwise), with qc_trajectory's kind (quadcosim_kernels.h).
TRAJECTORY_KINDS = {Helix: 0, Hover: 1, FigureEight: 2, Waypoints: 3}
# qc_esspc_compute's return codes (quadcosim_kernels.h)
_NOT_POSITIVE_DEFINITE, _QP_FAILED, _DOMAIN, _BAD_TIME, _NOT_HELD, _NO_SOLVER, _NO_MEMORY = \
    range(2, 9)
#: qc_bounded_qp: (context, n, G, f, lower, upper, x) -> 0 when solved.
QP_FUNCTION = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_int, *[ctypes.c_void_p] * 5)


def _doubles(values) -> ctypes.Array:
    values = [float(v) for v in values]
    return (ctypes.c_double * len(values))(*values)


class CompiledTrajectory(Trajectory):
    """A trajectory of :data:`TRAJECTORY_KINDS` evaluated by ``qc_trajectory_evaluate`` (same
    bits as its own ``evaluate``; a way-point spline's second derivatives are computed in C,
    by ``qc_spline_second_derivatives``). The E-SSPC kernel evaluates the same structure.

    Parameters
    ----------
    trajectory : Helix, Hover, FigureEight or Waypoints
        The reference (positions in m, times in s, angles in rad); its values are copied.

    Raises
    ------
    TypeError
        Another kind of trajectory (:meth:`supports`).
    """

    def __init__(self, trajectory: Trajectory):
        if not self.supports(trajectory):
            raise TypeError(f"the kernels cannot evaluate a {type(trajectory).__name__}")
        self._lib = library()
        self.trajectory = trajectory
        c = self._c = TrajectoryStruct()
        c.kind = TRAJECTORY_KINDS[type(trajectory)]
        if isinstance(trajectory, Helix):
            c.radius, c.omega, c.z0 = trajectory.radius, trajectory.omega, trajectory.z0
            c.climb_rate, c.yaw = trajectory.climb_rate, trajectory.yaw
            c.center_x, c.center_y = trajectory.center_x, trajectory.center_y
        elif isinstance(trajectory, Hover):
            c.center_x, c.center_y, c.z0, c.yaw = (trajectory.x, trajectory.y, trajectory.z,
                                                   trajectory.yaw)
        elif isinstance(trajectory, FigureEight):
            c.radius, c.omega, c.z0 = trajectory.amplitude, trajectory.omega, trajectory.z
            c.yaw, c.center_x, c.center_y = (trajectory.yaw, trajectory.center_x,
                                             trajectory.center_y)
        else:
            n = c.n = trajectory.times.size
            self._arrays = (_doubles(trajectory.times), _doubles(trajectory.positions.ravel()),
                            _doubles(trajectory.yaw_values), (ctypes.c_double * (3 * n))())
            work = (ctypes.c_double * (3 * n))()
            times, positions, yaw, m2 = map(ctypes.addressof, self._arrays)
            self._lib.qc_spline_second_derivatives(n, times, positions, ctypes.addressof(work),
                                                   m2)
            c.times, c.positions, c.yaw_values, c.second_derivatives = times, positions, yaw, m2
        self._point = TrajectoryPointStruct()

    @staticmethod
    def supports(trajectory: Trajectory) -> bool:
        """Whether the kernels evaluate ``trajectory`` (its type is one of
        :data:`TRAJECTORY_KINDS`).

        Parameters
        ----------
        trajectory : Trajectory
            Any reference.
        """
        return type(trajectory) in TRAJECTORY_KINDS

    @property
    def second_derivatives(self) -> np.ndarray | None:
        """The way-point spline's second derivatives at the knots (n × 3, m/s²) as the kernel
        computed them, a copy; None for the other kinds."""
        if self._c.kind != TRAJECTORY_KINDS[Waypoints]:
            return None
        return np.array(self._arrays[3][:]).reshape(-1, 3)

    def evaluate(self, t: float) -> TrajectoryPoint:
        """Same as the trajectory's own ``evaluate`` (s → m, m/s, m/s², rad), in C; raises
        where it raises (ValueError for sin or cos of an infinite angle, IndexError for a
        NaN time on a spline)."""
        c, o = self._c, self._point
        c.error = 0
        self._lib.qc_trajectory_evaluate(ctypes.addressof(c), t, ctypes.addressof(o))
        if c.error:
            raise (ValueError("math domain error") if c.error == 1 else
                   IndexError("the way-point spline has no segment at t = nan"))
        return TrajectoryPoint(tuple(o.position), tuple(o.velocity), tuple(o.acceleration),
                               o.yaw)


    def positions(self, time: np.ndarray) -> np.ndarray:
        """The positions of :meth:`evaluate` at many instants, in one C call.

        Parameters
        ----------
        time : array of shape (n,)
            Instants (s), finite.

        Returns
        -------
        ndarray of shape (n, 3)
            Reference (x, y, z) at each instant (m), the bits of ``evaluate(t).position``.

        Raises
        ------
        ValueError, IndexError
            Where :meth:`evaluate` raises for one of the instants.
        """
        time = np.ascontiguousarray(time, dtype=np.float64)
        out = np.empty((time.size, 3))
        c = self._c
        c.error = 0
        self._lib.qc_trajectory_positions(ctypes.addressof(c), time.size, time.ctypes.data,
                                          out.ctypes.data)
        if c.error:
            raise (ValueError("math domain error") if c.error == 1 else
                   IndexError("the way-point spline has no segment at t = nan"))
        return out


def compiled_trajectory(trajectory: Trajectory, compiled: bool | None = None) -> Trajectory:
    """``trajectory`` as a :class:`CompiledTrajectory` (the same bits, and
    :meth:`CompiledTrajectory.positions` of many instants in one C call) when
    :func:`use_compiled` decides so and the kernels evaluate its kind; else ``trajectory``.

    Parameters
    ----------
    trajectory : Trajectory
        The reference.
    compiled : bool or None
        See :func:`use_compiled`.
    """
    if use_compiled(compiled) and CompiledTrajectory.supports(trajectory):
        return CompiledTrajectory(trajectory)
    return trajectory


def esspc_controller(params: ESSPCParameters, trajectory: Trajectory,
                     compiled: bool | None = None) -> ESSPCController:
    """An :class:`~.esspc.ESSPCController`, on the kernels as :func:`use_compiled` decides and
    when the kernels evaluate the trajectory (:meth:`CompiledTrajectory.supports`; otherwise
    the Python controller).

    Parameters
    ----------
    params : ESSPCParameters
        Tuning and nominal model.
    trajectory : Trajectory
        The reference.
    compiled : bool or None
        See :func:`use_compiled`.
    """
    if use_compiled(compiled) and CompiledTrajectory.supports(trajectory):
        return CompiledESSPC(params, trajectory)
    return ESSPCController(params, trajectory)


def _free_esspc(lib, c) -> None:
    lib.qc_esspc_free(ctypes.addressof(c))


def _array(address: int, shape: tuple[int, ...]) -> np.ndarray:
    """A numpy view of doubles at a C address."""
    return np.ctypeslib.as_array(ctypes.cast(address, ctypes.POINTER(ctypes.c_double)), shape)


class _QPBridge:
    """qc_bounded_qp for the kernel: the Python model's :func:`~.esspc.bounded_qp` (DAQP) on
    copies of the kernel's arrays. An exception is kept in ``error`` (for
    :meth:`CompiledESSPC._raise`) and reported to the kernel as a failure. Holds no reference
    to its controller, so that the controller is freed as soon as it is unused."""

    def __init__(self):
        self.error = None

    def __call__(self, context, n, G, f, lower, upper, x) -> int:
        try:
            solution = esspc.bounded_qp(_array(G, (n, n)).copy(), _array(f, (n,)).copy(),
                                        _array(lower, (n,)).copy(), _array(upper, (n,)).copy())
            _array(x, (n,))[:] = solution
            return 0
        except BaseException as exc:  # re-raised by CompiledESSPC._raise, whatever it is
            self.error = exc
            return 1


class CompiledESSPC(ESSPCController):
    """:class:`~.esspc.ESSPCController` with its horizon problems, trajectory, disturbance
    observer and sample in ``qc_esspc`` (same parameters, same bits): the prediction and
    weight matrices are built in C once, and each sample is one C call.

    The constrained mode's QP is the Python model's own :func:`~.esspc.bounded_qp` (the daqp
    package), which the kernel calls back with G, f and the bounds: DAQP compiled from its
    sources would round otherwise than the daqp wheel (docs/performance.md), so this keeps
    the bits of the reference. Everything else of a constrained sample is C.

    Parameters
    ----------
    params : ESSPCParameters
        Tuning and nominal model (T in s, horizons, weights, m in kg, g in m/s²), validated.
    trajectory : Helix, Hover, FigureEight or Waypoints
        The reference the virtual vehicle flies (:class:`CompiledTrajectory`).
    """

    def __init__(self, params: ESSPCParameters, trajectory: Trajectory):
        self.params = params.validate()
        self.trajectory = trajectory
        self._compiled_trajectory = CompiledTrajectory(trajectory)
        lib = self._lib = library()
        c = self._c = ESSPCStruct()
        p = self.params
        c.T, c.m, c.g, c.max_tilt = p.sample_time, p.m, p.g, p.max_tilt
        c.U1_min, c.U1_max, c.lead, c.tau = (p.U1_min, p.U1_max, p.feedforward_lead,
                                             p.observer_time_constant)
        c.Qz[:], c.Rz, c.Qxy[:], c.Rxy[:] = p.Qz, p.Rz, p.Qxy, p.Rxy
        c.N2_z, c.Nu_z, c.N2_xy, c.Nu_xy = p.N2_z, p.Nu_z, p.N2_xy, p.Nu_xy
        c.constrained, c.observer = bool(p.constrained), bool(p.disturbance_observer)
        c.trajectory = self._compiled_trajectory._c  # a copy; its arrays stay ours
        self._bridge = _QPBridge()
        self._qp = QP_FUNCTION(self._bridge)  # kept alive with the structure that points to it
        c.qp = ctypes.cast(self._qp, ctypes.c_void_p).value
        self._address = ctypes.addressof(c)
        if lib.qc_esspc_init(self._address):
            raise MemoryError("the E-SSPC kernel could not allocate its horizon problems")
        weakref.finalize(self, _free_esspc, lib, c)
        self._state, self._out = (ctypes.c_double * 9)(), (ctypes.c_double * 12)()
        self._compute = lib.qc_esspc_compute
        self._state_address, self._out_address = (ctypes.addressof(self._state),
                                                  ctypes.addressof(self._out))

    def _raise(self, status: int):
        """Raise what the Python model raises where qc_esspc_compute returned ``status``."""
        if status == _QP_FAILED and self._bridge.error is not None:
            error, self._bridge.error = self._bridge.error, None
            raise error
        raise {_NOT_POSITIVE_DEFINITE: np.linalg.LinAlgError("matrix is not positive definite"),
               _QP_FAILED: FloatingPointError(f"the constrained E-SSPC QP failed (DAQP exit "
                                              f"flag {self._c.qp_status})"),
               _DOMAIN: ValueError("math domain error"),
               _BAD_TIME: IndexError("the way-point spline has no segment at t = nan"),
               _NOT_HELD: TypeError("the disturbance observer's last sample holds no thrust "
                                    "(that sample failed)"),
               }.get(status, RuntimeError(f"qc_esspc_compute returned {status}"))

    @property
    def observer(self) -> DisturbanceObserver | None:
        """The disturbance observer's memory as a :class:`~.esspc.DisturbanceObserver` (a copy
        made from the structure), None for the paper's law."""
        if not self._c.observer:
            return None
        p = self.params
        copy = DisturbanceObserver(p.m, p.g, p.observer_time_constant)
        copy.set_state(self.get_state())
        return copy

    def horizon_matrices(self) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The kernel's horizon problems: ``{"height": (M, F, r), "xy": (M, F, r)}``, copies
        of the (k × k, k × n, k) arrays of :class:`~.esspc.HorizonProblem` (dimensionless
        weights times the error units of eqs. 22 and 23)."""
        def copy(h):
            return (_array(h.M, (h.k, h.k)).copy(), _array(h.F, (h.k, h.n)).copy(),
                    _array(h.r, (h.k,)).copy())

        return {"height": copy(self._c.height), "xy": copy(self._c.xy)}

    def get_state(self):
        """Same as :meth:`ESSPCController.get_state <.esspc.ESSPCController.get_state>`: the
        same data, from the structure."""
        c = self._c
        if not c.observer:
            return None
        last = None
        if c.has_last:
            last = [c.last_t, c.last_v[:], c.last_U1 if c.held else None,
                    c.last_a[:] if c.held else None]
        return {"estimate": c.estimate[:], "last": last}

    def set_state(self, state) -> None:
        """Same as :meth:`ESSPCController.set_state <.esspc.ESSPCController.set_state>`, into
        the structure.

        Parameters
        ----------
        state : dict or None
            The disturbance observer's memory (ignored for the paper's law).
        """
        c = self._c
        if not c.observer:
            return
        estimate, last = tuple(state["estimate"]), state["last"]
        if last is not None:
            t, velocity, U1, acceleration = (float(last[0]), tuple(last[1]), last[2],
                                             None if last[3] is None else tuple(last[3]))
        c.estimate[:] = estimate
        c.has_last = last is not None
        if last is not None:
            c.last_t, c.last_v[:] = t, velocity
            c.held = U1 is not None
            if U1 is not None:
                c.last_U1, c.last_a[:] = U1, acceleration

    def compute(self, t: float, state) -> ESSPCOutput:
        """Same as :meth:`ESSPCController.compute <.esspc.ESSPCController.compute>`, in C.

        Parameters
        ----------
        t : float
            Sample time (s).
        state : sequence of at least 9 floats
            The measured plant state (m, m/s, rad).
        """
        self._state[:] = tuple(state[:9])
        status = self._compute(self._address, t, self._state_address, self._out_address)
        if status:
            self._raise(status)
        return ESSPCOutput(*self._out)

    def io_sampler(self, values, inputs: int, outputs: int):
        """The E-SSPC FMU's sample as one C call on its buffer of Real values.

        Parameters
        ----------
        values : ctypes array of doubles
            The FMU's Real values.
        inputs : int
            Index of the 12 measured states in ``values``.
        outputs : int
            Index of the 10 outputs U1, φ_ref, θ_ref, ψ_ref, x_ref, y_ref, z_ref, U1_ref, u_x,
            u_y (N, rad, m, N, 1) in ``values``.

        Returns
        -------
        callable
            ``sample(t)``: computes at t (s), writes the outputs and returns True; returns
            False, writing nothing, for a non-finite command (the observer advanced, as the
            Python model's does); raises what :meth:`compute` raises.
        """
        compute, ref, base = self._lib.qc_esspc_compute_io, self._address, ctypes.addressof(values)
        size = ctypes.sizeof(ctypes.c_double)
        at_in, at_out = base + size * inputs, base + size * outputs

        def sample(t: float) -> bool:
            status = compute(ref, t, at_in, at_out)
            if status > 1:
                self._raise(status)
            return status == 0

        return sample


__all__ = ["ABI_VERSION", "COMPILE_FLAGS", "CompiledESSPC", "CompiledHinf", "CompiledPlant",
           "CompiledTrajectory", "CompiledWind", "ENVIRONMENT_VARIABLE", "ESSPC_ABI_VERSION",
           "ESSPC_HEADER", "LIBRARY", "LOOP_ROW", "SOURCE", "TRAJECTORY_KINDS", "WIND_ABI_VERSION",
           "closed_loop_run", "compiled_trajectory", "esspc_controller", "hinf_controller",
           "library", "quadrotor_plant", "status", "substeps_usable", "use_compiled",
           "wind_model"]
