"""The pythonfmu flavour of quadcosim's FMUs: a declarative variable table over a ``models``
object.

Every FMU class takes its variables from the tables of :mod:`.variables` (:class:`Variable`:
name, causality, variability, unit, description, start, range; the native FMUs of
``fmus/native`` generate their model descriptions from the same tables) and implements three
hooks:

``_setup()``
    build the model from the parameter values (raise ``ParameterError`` naming the parameter);
``_step(t, h)``
    advance over [t, t + h] reading its inputs and writing its outputs;
``_model_state()`` / ``_restore_model_state(state)``
    the model's complete internal state as JSON-ready data (for fmi2Get/SetFMUstate).

The base class turns that into an FMI 2.0 slave that never raises: problems are logged with
status fmi2Error (the status shim in ``fmus/shim`` turns a logged error into the return status
fmi2Error) and the instance refuses to go on. It also writes the parts of
``modelDescription.xml`` that pythonfmu does not: units, declared types and ranges, calculated
parameters, ``ModelStructure`` with dependencies, ``DefaultExperiment``, and for a
sampled-data controller the vendor annotation that names its sample-period parameter::

    <VendorAnnotations><Tool name="quadcosim">
      <SampledData periodParameter="sample_time"/>
    </Tool></VendorAnnotations>

Values live in one store per type, indexed by value reference: the Real values in a C array
of doubles (a ctypes array, so that adapters read their inputs and write their outputs as
slices and the C kernels work on it in place), the others in a list. The status shim serves
``fmi2GetReal``/``fmi2SetReal`` of Real variables from that array itself, without entering
Python: once per instance it asks, through ``fmi2GetString`` of the reserved value reference
:data:`SHARED_VALUES_VR`, for the array's address and a flag per value reference (Real; Real
input) and the initialisation-mode word. It serves a get when every value reference is Real
and the instance is not in initialisation mode (where calculated values are computed on
demand), a set when every value reference is a Real input and every value finite; anything
else — wrong types, non-finite values, parameters (fixed or tunable), outputs — goes through
:meth:`QuadcosimSlave._get`/``_set`` here, which check it and log the error, as before. There
is one store of every value, so the FMU state (``fmi2GetFMUstate`` …) is the array's content
and cannot drift from what the shim serves.
"""

from __future__ import annotations

import ctypes
import math
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from ..models.parameters import ParameterError
from .variables import (  # noqa: F401 - Variable, real_inputs, held_outputs: the adapters'
    AUTHOR,
    COPYRIGHT,
    DECLARED_TYPES,
    DEFAULT_STEP,
    DEFAULT_STOP,
    LICENSE,
    LOG_CATEGORIES,
    SAMPLED_DATA_ELEMENT,
    UNITS,
    VENDOR_TOOL,
    VERSION,
    Variable,
    held_outputs,
    real_inputs,
)

#: The value reference at which the status shim asks for the shared values (once per
#: instance, right after instantiation or reset; fmus/shim/fmi2_status_shim.c), the answer's
#: first word and format version, and the flags of each value reference in it.
SHARED_VALUES_VR = 0x7FFFFFFF
SHARED_VALUES_TAG, SHARED_VALUES_VERSION = "quadcosim-shared-values", 1
SHARED_REAL, SHARED_REAL_INPUT = 1, 2


_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
              "parameter": Fmi2Causality.parameter,
              "calculatedParameter": Fmi2Causality.calculatedParameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
                "fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable}
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


class QuadcosimSlave(Fmi2Slave):
    """Base of the three FMUs (see module docstring). Subclasses set the class attributes.

    Parameters
    ----------
    **kwargs
        What pythonfmu passes to a slave (``instance_name``, ``resources`` the FMU's
        resources folder, ``visible``), handed on to :class:`pythonfmu.Fmi2Slave`.
    """

    VARIABLES: tuple[Variable, ...] = ()
    # DefaultExperiment (fmus/variables.py says why 1 ms)
    DEFAULT_STEP = DEFAULT_STEP
    DEFAULT_STOP = DEFAULT_STOP
    # The parameter holding the sample period, written as the SampledData vendor annotation
    # (None: not a sampled-data controller)
    SAMPLE_PERIOD_PARAMETER: str | None = None
    author = AUTHOR
    license = LICENSE
    version = VERSION
    copyright = COPYRIGHT

    log_categories = dict(LOG_CATEGORIES)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=self.DEFAULT_STOP,
                                                    step_size=self.DEFAULT_STEP)
        n = len(self.VARIABLES)
        # One store per value: Reals in _reals, the other types in _values (None where Real)
        self._reals = (ctypes.c_double * max(n, 1))()
        self._values: list = [None] * n
        self._shared_flags = (ctypes.c_ubyte * max(n, 1))()
        self._initialising = (ctypes.c_int * 1)()  # read by the shim: 1 in initialisation mode
        self._shared_offered = False
        self._is_real: list[bool] = []
        self._vr: dict[str, int] = {}
        self._variables_by_vr: list[Variable] = []
        self._vrs_by_type = {t: set() for t in _TYPES}
        for var in self.VARIABLES:
            self._register(var)
        self._fixed_vrs = {vr for vr, v in enumerate(self._variables_by_vr)
                           if v.variability == "fixed"}
        self.start_time = 0.0
        self.time = 0.0
        self.initialised = False
        self._calculated_vrs = {vr for vr, v in enumerate(self._variables_by_vr)
                                if v.causality in ("output", "calculatedParameter")}
        self.failure: str | None = None

    # -- variables --------------------------------------------------------------------
    def _register(self, var: Variable) -> None:
        vr = len(self._variables_by_vr)
        real = var.type == "Real"
        store = self._reals if real else self._values
        store[vr] = _ZERO[var.type] if var.start is None else var.start
        if real:
            self._shared_flags[vr] = SHARED_REAL | (SHARED_REAL_INPUT if var.causality == "input"
                                                    else 0)
        self._is_real.append(real)
        self._vr[var.name] = vr
        self._variables_by_vr.append(var)
        self._vrs_by_type[var.type].add(vr)
        kwargs = dict(causality=_CAUSALITY[var.causality],
                      variability=_VARIABILITY[var.variability], description=var.description,
                      getter=lambda: store[vr], setter=lambda value: store.__setitem__(vr, value))
        if var.causality in ("parameter", "input"):
            kwargs["start"] = var.start
        if var.causality == "parameter":
            kwargs["initial"] = Fmi2Initial.exact
        elif var.causality == "calculatedParameter" or var.causality == "output":
            kwargs["initial"] = Fmi2Initial.calculated
        self.register_variable(_TYPES[var.type](var.name, **kwargs))

    def value(self, name: str):
        """Current value of a variable by name."""
        vr = self._vr[name]
        return self._reals[vr] if self._is_real[vr] else self._values[vr]

    def parameter_values(self) -> dict:
        """Name → current value of every parameter: what each FMU's ``build_model`` takes."""
        return {v.name: self.value(v.name) for v in self.VARIABLES if v.causality == "parameter"}

    def set_value(self, name: str, value) -> None:
        """Set a variable by name, without the checks of fmi2Set* (for the FMU's own outputs
        and calculated parameters).

        Parameters
        ----------
        name : str
            FMI name of the variable.
        value : float, int, bool or str
            The new value, of the variable's type and in its unit.
        """
        vr = self._vr[name]
        (self._reals if self._is_real[vr] else self._values)[vr] = value

    def vr(self, name: str) -> int:
        """Value reference of a variable by name: its index in ``VARIABLES`` and in the value
        stores (``_reals``, where adapters read their inputs and write their outputs)."""
        return self._vr[name]

    def _get(self, vrs, kind):
        if not self._vrs_by_type[kind].issuperset(vrs):
            self._wrong_type("Get", vrs, kind)
            return [_ZERO[kind]] * len(vrs)
        if self._initialising[0] and not self._calculated_vrs.isdisjoint(vrs):
            # initial="calculated" values asked for in initialisation mode: compute them from
            # the parameters and inputs set so far (exitInitializationMode does it again)
            self._guard(self._compute_initial_values)
        values = self._reals if kind == "Real" else self._values
        return [values[vr] for vr in vrs]

    def _set(self, vrs, new_values, kind):
        if not self._vrs_by_type[kind].issuperset(vrs):
            self._wrong_type("Set", vrs, kind)
            return
        values = self._reals if kind == "Real" else self._values
        for vr, value in zip(vrs, new_values):
            var = self._variables_by_vr[vr]
            if kind == "Real" and not math.isfinite(value):
                self._error(f"{var.causality} '{var.name}' must be finite, got {value}")
                return
            if self.initialised and vr in self._fixed_vrs:
                self._error(f"parameter '{var.name}' is fixed and cannot be changed after "
                            "initialisation")
                return
            if var.causality in ("output", "calculatedParameter"):
                self._error(f"{var.causality} '{var.name}' cannot be set")
                return
            values[vr] = value
            if self.initialised and var.variability == "tunable":
                self._guard(self._tunable_changed, var.name)

    def _wrong_type(self, verb, vrs, kind):
        wrong = sorted(set(vrs) - self._vrs_by_type[kind])
        self._error(f"fmi2{verb}{kind}: value references {wrong} are not {kind} variables")

    def get_real(self, vrs):
        """fmi2GetReal when the status shim does not serve it itself (it serves a call for
        Real variables only, outside initialisation mode).

        Parameters
        ----------
        vrs : list of int
            Value references of Real variables; any other makes the call a logged fmi2Error
            that returns zeros. In initialisation mode, outputs and calculated parameters are
            first computed from the values set so far.

        Returns
        -------
        list of float
            The values, in the variables' units.
        """
        return self._get(vrs, "Real")

    def get_integer(self, vrs):
        """fmi2GetInteger, checked as :meth:`get_real` describes.

        Parameters
        ----------
        vrs : list of int
            Value references of Integer variables.

        Returns
        -------
        list of int
            The values.
        """
        return self._get(vrs, "Integer")

    def get_boolean(self, vrs):
        """fmi2GetBoolean, checked as :meth:`get_real` describes.

        Parameters
        ----------
        vrs : list of int
            Value references of Boolean variables.

        Returns
        -------
        list of bool
            The values.
        """
        return self._get(vrs, "Boolean")

    def get_string(self, vrs):
        """fmi2GetString, checked as :meth:`get_real` describes; also answers the status
        shim's one request for the shared values.

        Parameters
        ----------
        vrs : list of int
            Value references of String variables; the first request for exactly
            ``[SHARED_VALUES_VR]`` gets the description of the shared Real values (module
            docstring), any later one is a bad reference.

        Returns
        -------
        list of str
            The values.
        """
        if not self._shared_offered and list(vrs) == [SHARED_VALUES_VR]:
            self._shared_offered = True  # asked once, by the shim: later it is a bad reference
            return [self._shared_values()]
        return self._get(vrs, "String")

    def _shared_values(self) -> str:
        """What the shim parses (fmi2_status_shim.c, share_values): tag, version, number of
        value references, addresses of the Real values, of their flags and of the
        initialisation-mode word (hex)."""
        return (f"{SHARED_VALUES_TAG} {SHARED_VALUES_VERSION} {len(self._variables_by_vr)} "
                f"{ctypes.addressof(self._reals):x} {ctypes.addressof(self._shared_flags):x} "
                f"{ctypes.addressof(self._initialising):x}")

    def set_real(self, vrs, values):
        """fmi2SetReal when the status shim does not serve it itself (it serves a call that
        sets only Real inputs, to finite values).

        A value reference of another type makes the call a logged fmi2Error that sets
        nothing. Otherwise the values are set in order, and the first that is not finite,
        belongs to an output or calculated parameter, or to a fixed parameter after
        initialisation is a logged fmi2Error that ends the call (the values before it stay
        set). A tunable parameter set after initialisation is passed on to the model
        (``_tunable_changed``).

        Parameters
        ----------
        vrs : list of int
            Value references of Real variables.
        values : list of float
            The new values, in the variables' units.
        """
        self._set(vrs, values, "Real")

    def set_integer(self, vrs, values):
        """fmi2SetInteger, checked as :meth:`set_real` describes (except for finiteness).

        Parameters
        ----------
        vrs : list of int
            Value references of Integer variables.
        values : list of int
            The new values.
        """
        self._set(vrs, values, "Integer")

    def set_boolean(self, vrs, values):
        """fmi2SetBoolean, checked as :meth:`set_real` describes (except for finiteness).

        Parameters
        ----------
        vrs : list of int
            Value references of Boolean variables.
        values : list of bool
            The new values.
        """
        self._set(vrs, values, "Boolean")

    def set_string(self, vrs, values):
        """fmi2SetString, checked as :meth:`set_real` describes (except for finiteness).

        Parameters
        ----------
        vrs : list of int
            Value references of String variables.
        values : list of str
            The new values.
        """
        self._set(vrs, values, "String")

    # -- errors -----------------------------------------------------------------------
    def _error(self, message: str) -> None:
        """Log ``message`` with status fmi2Error and refuse every later step."""
        if self.failure is None:
            self.failure = message
        self.log(message, Fmi2Status.error, "logStatusError")

    def _guard(self, fn, *args):
        """Call ``fn``; a ParameterError or any exception becomes a logged fmi2Error."""
        try:
            return fn(*args)
        except ParameterError as exc:
            self._error(str(exc))
        except Exception as exc:  # never let an exception reach pythonfmu (fmi2Fatal)
            self._error(f"{type(exc).__name__}: {exc}")
        return None

    # -- life cycle -------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        """fmi2SetupExperiment: the FMU's time starts at ``start_time``.

        Parameters
        ----------
        start_time : float
            Start time t0 of the simulation (s); sample instants are t0 + kT.
        stop_time : float or None
            Stop time (s); not used (the FMU can be stepped past it).
        tolerance : float or None
            Not used: the models are fixed-step.
        """
        self.start_time = self.time = float(start_time)

    def enter_initialization_mode(self):
        """fmi2EnterInitializationMode: flags the mode for this class and for the status shim,
        which then leaves every get to Python (calculated values are computed on demand)."""
        self._initialising[0] = 1

    def exit_initialization_mode(self):
        """fmi2ExitInitializationMode: checks the parameters, builds the model (``_setup``),
        computes the calculated parameters and initial outputs; an earlier failure or a bad
        parameter is a logged fmi2Error and the instance stays uninitialised."""
        self._initialising[0] = 0
        if self.failure is not None:
            self._error(f"cannot initialise: {self.failure}")
            return
        self._guard(self._initialise)

    def _compute_initial_values(self) -> None:
        self._validate_parameters()
        self._setup()
        self._compute_calculated_parameters()
        self._initial_outputs()

    def _initialise(self) -> None:
        self._compute_initial_values()
        self.initialised = True
        self.log(f"initialised at t = {self.start_time} s", Fmi2Status.ok, "logEvents")

    def do_step(self, current_time, step_size):
        """fmi2DoStep: advance over [current_time, current_time + step_size] (``_step``).

        Refused with a logged fmi2Error after an earlier failure, before initialisation, for
        a step that is not finite and > 0, or at a time other than the FMU's; a failure of the
        model is logged the same way and the FMU's time does not advance.

        Parameters
        ----------
        current_time : float
            Communication point t at which the step starts (s); must be the FMU's time to
            within 1e-9·max(1 s, |t|).
        step_size : float
            Communication step h (s), > 0.

        Returns
        -------
        bool
            Always True: pythonfmu's export library would turn False into fmi2Discard;
            errors reach the host as fmi2Error through the status shim.
        """
        if self.failure is not None:
            self.log(f"refusing to step: {self.failure}", Fmi2Status.error, "logStatusError")
            return True
        if not self.initialised:
            self._error("fmi2DoStep called before initialisation")
            return True
        if not (math.isfinite(step_size) and step_size > 0):
            self._error(f"communication step must be a finite number > 0, got {step_size}")
            return True
        if abs(current_time - self.time) > 1e-9 * max(1.0, abs(self.time)):
            self._error(f"fmi2DoStep at t = {current_time} s, but the FMU is at t = {self.time} s")
            return True
        try:  # _guard, written out: this runs at every step
            self._step(current_time, step_size)
        except ParameterError as exc:
            self._error(str(exc))
        except Exception as exc:  # never let an exception reach pythonfmu (fmi2Fatal)
            self._error(f"{type(exc).__name__}: {exc}")
        if self.failure is None:
            self.time = current_time + step_size
        return True

    # -- FMU state --------------------------------------------------------------------
    def _get_fmu_state(self):
        model = self._model_state() if self.initialised else None
        reals, others = self._reals, self._values
        values = [reals[vr] if real else others[vr] for vr, real in enumerate(self._is_real)]
        return {"values": values, "time": self.time, "start_time": self.start_time,
                "initialised": self.initialised, "failure": self.failure, "model": model}

    def _set_fmu_state(self, state):
        # in place: the shim holds the address of the Real values
        reals, others = self._reals, self._values
        for vr, (real, value) in enumerate(zip(self._is_real, state["values"])):
            if real:
                reals[vr] = value
            else:
                others[vr] = value
        self.time, self.start_time = state["time"], state["start_time"]
        self.failure = state["failure"]
        self.initialised = state["initialised"]
        if self.initialised:
            self._guard(self._restore, state["model"])

    def _restore(self, model_state) -> None:
        self._setup()
        self._restore_model_state(model_state)

    # -- hooks --------------------------------------------------------------------------
    def _validate_parameters(self) -> None:
        """Finite values for every Real parameter (models check the ranges)."""
        for var in self.VARIABLES:
            if var.causality == "parameter" and var.type == "Real":
                value = self.value(var.name)
                if not math.isfinite(value):
                    raise ParameterError(f"parameter '{var.name}' must be finite, got {value}")

    def _setup(self) -> None:
        raise NotImplementedError

    def _compute_calculated_parameters(self) -> None:
        """Set the values of calculatedParameter variables (none by default)."""

    def _initial_outputs(self) -> None:
        raise NotImplementedError

    def _step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def _tunable_changed(self, name: str) -> None:
        """A tunable parameter was set during simulation (nothing to do by default)."""

    def _model_state(self):
        raise NotImplementedError

    def _restore_model_state(self, state) -> None:
        raise NotImplementedError

    # -- modelDescription.xml -----------------------------------------------------------
    def to_xml(self, model_options=None) -> Element:
        root = super().to_xml(model_options or {})
        root.set("generationTool", f"quadcosim {VERSION} ({root.get('generationTool')})")
        used_units = {v.unit for v in self.VARIABLES if v.unit}
        units = Element("UnitDefinitions")
        types = Element("TypeDefinitions")
        for unit in sorted(used_units):
            u = SubElement(units, "Unit", name=unit)
            SubElement(u, "BaseUnit", {k: str(e) for k, e in UNITS[unit].items()})
            type_name, quantity = DECLARED_TYPES[unit]
            simple = SubElement(types, "SimpleType", name=type_name)
            SubElement(simple, "Real", quantity=quantity, unit=unit)
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, units)
        root.insert(position + 1, types)
        if self.SAMPLE_PERIOD_PARAMETER is not None:
            # schema order: ... DefaultExperiment, VendorAnnotations, ModelVariables
            vendor = Element("VendorAnnotations")
            tool = SubElement(vendor, "Tool", name=VENDOR_TOOL)
            SubElement(tool, SAMPLED_DATA_ELEMENT, periodParameter=self.SAMPLE_PERIOD_PARAMETER)
            root.insert(list(root).index(root.find("ModelVariables")), vendor)
        by_name = {v.name: v for v in self.VARIABLES}
        index = {}
        for i, sv in enumerate(root.find("ModelVariables"), start=1):
            var = by_name[sv.get("name")]
            index[var.name] = i
            real = sv.find("Real")
            if real is not None and real.get("start") is not None:
                # pythonfmu writes %.16g, which does not always read back as the same float
                # (0.0084 -> 0.008399999999999999): the shortest exact form does
                real.set("start", repr(float(var.start)))
            if var.unit:
                real.set("declaredType", DECLARED_TYPES[var.unit][0])
                real.set("unit", var.unit)
            for bound in ("min", "max"):
                if getattr(var, bound) is not None:
                    real.set(bound, repr(float(getattr(var, bound))))
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        for var in self.VARIABLES:
            if var.causality == "output":
                # outputs change only in fmi2DoStep: no direct feed-through from inputs
                SubElement(outputs, "Unknown", index=str(index[var.name]), dependencies="")
        initial = SubElement(structure, "InitialUnknowns")
        for var in self.VARIABLES:
            if var.causality in ("output", "calculatedParameter"):
                attrib = {"index": str(index[var.name])}
                if var.depends_on is not None:
                    attrib["dependencies"] = " ".join(str(index[n]) for n in var.depends_on)
                SubElement(initial, "Unknown", attrib)
        return root


_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


class SampledDataSlave(QuadcosimSlave):
    """A digital controller with its own sample time T (parameter ``sample_time``).

    Stepped at any communication step h that divides T, it samples its inputs at its sample
    instants t0 + kT, computes, and holds its outputs until the next instant; stepped at h = T
    it computes at every step. A step that does not divide T is an fmi2Error, never a silent
    drift. Subclasses implement ``_sample(t)`` and keep their model in ``self.model``, with
    ``get_state()`` and ``set_state(state)``: the initial outputs and the FMU state follow.
    """

    SAMPLE_PERIOD_PARAMETER = "sample_time"

    def _setup_sampling(self) -> None:
        period = self.SAMPLE_PERIOD_PARAMETER
        self.sample_time = self.value(period)
        if not (math.isfinite(self.sample_time) and self.sample_time > 0):
            raise ParameterError(f"parameter '{period}' must be a finite number > 0, "
                                 f"got {self.sample_time}")
        self.next_sample = 0  # index k of the next sample instant t0 + kT
        self._dividing_step = None  # the last communication step found to divide T

    def _step(self, t: float, h: float) -> None:
        T = self.sample_time
        if h != self._dividing_step:
            ratio = T / h
            if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
                self._error(f"communication step {h} s does not divide "
                            f"{self.SAMPLE_PERIOD_PARAMETER} = {T} s")
                return
            self._dividing_step = h
        k = (t - self.start_time) / T
        nearest = round(k)
        if abs(k - nearest) * T < 1e-6 * h and nearest == self.next_sample:
            # the sample instant t0 + kT, whatever the communication step that reached it
            self._sample(self.start_time + self.next_sample * T)
            self.next_sample += 1

    def _sample(self, t: float) -> None:
        raise NotImplementedError

    def _initial_outputs(self) -> None:
        # What the model would output at t0 from the inputs set during initialisation,
        # without advancing its state: the sample at t0 is taken again by the first step.
        saved = self.model.get_state()
        self._sample(self.start_time)
        self.model.set_state(saved)

    def _model_state(self):
        return {"next_sample": self.next_sample, "model": self.model.get_state()}

    def _restore_model_state(self, state) -> None:
        self.next_sample = state["next_sample"]
        self.model.set_state(state["model"])
