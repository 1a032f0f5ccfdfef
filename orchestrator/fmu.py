"""FMU files: reading model descriptions, and the resolvers that find the file of an instance.

:func:`read_fmu` reads FMI 2.0 and FMI 3.0 co-simulation FMUs into one
:class:`~.structure.FmuDescription`: FMI 3.0's types map onto the master's (Float64 is
``Real``, the integer types ``Integer``: :data:`~.structure.FMI3_TYPES`), its
``instantiationToken`` is the ``guid``, and the FMI version is kept for the slave
(:mod:`.slave`). The sampled-data annotation is read from either version's place
(:func:`quadcosim.annotations.sample_period_parameter`).

A scenario names each instance's FMU with a string (``fmu = "…"``). Which file that is, is
decided by an *FMU resolver* given to :func:`~quadcosim.orchestrator.resolve.resolve_scenario`
(libcosim's ``model_uri_resolver``): :class:`PathResolver` only reads files, relative to the
scenario; an application can resolve names of its own (quadcosim.paper builds the project's
FMUs). Loading a scenario therefore never compiles anything unless the caller asked for it.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Protocol

from quadcosim.annotations import sample_period_parameter
from quadcosim.errors import UserError

from .structure import FMI3_TYPES, FmuDescription, ModelVariable

#: What a unit's BaseUnit may say (FMI 2.0 and 3.0: exponents of the SI base units, factor,
#: offset).
BASE_UNIT_ATTRIBUTES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")


class FmuResolver(Protocol):
    """Finds the ``.fmu`` file that an instance's ``fmu`` string names.

    It may also return an :class:`~.structure.FmuDescription` directly: a model that is not
    a file (the orchestrator's tests describe pure-Python mock slaves this way).
    """

    def __call__(self, spec: str, base_dir: Path, where: str) -> Path | FmuDescription:
        """The file (or description), or a :class:`UserError` that starts with ``where``."""


class PathResolver:
    """Resolves ``fmu`` strings as file paths, relative ones against the scenario's folder."""

    def __call__(self, spec: str, base_dir: Path, where: str) -> Path:
        path = Path(spec)
        if not path.is_absolute():
            path = base_dir / path
        if not path.is_file():
            raise UserError(f"{where}: FMU file not found: {path}")
        return path


def _start_value(variable, kind: str):
    start = variable.start
    if start is None:
        return None
    if kind == "Real":
        return float(start)
    if kind in ("Integer", "Enumeration"):
        return int(start)
    if kind == "Boolean":
        return start if isinstance(start, bool) else str(start).lower() in ("true", "1")
    return str(start)


def _master_type(variable, fmi3: bool) -> tuple[str, str | None]:
    """The master's type of a variable and, for FMI 3.0, the model description's."""
    if not fmi3:
        return variable.type, None
    if variable.dimensions:  # an array: not a signal of the master's
        return f"{variable.type} array", variable.type
    return FMI3_TYPES.get(variable.type, variable.type), variable.type


def read_fmu(path: Path, where: str) -> FmuDescription:
    """The :class:`FmuDescription` of an FMI 2.0 or 3.0 co-simulation FMU, or a UserError.

    Parameters
    ----------
    path : Path
        The ``.fmu`` file.
    where : str
        Start of error messages (the scenario field that names the FMU).
    """
    from fmpy import read_model_description

    try:
        md = read_model_description(str(path), validate=False)
        with zipfile.ZipFile(path) as archive:
            period_parameter = sample_period_parameter(archive.read("modelDescription.xml"))
    except zipfile.BadZipFile:
        raise UserError(f"{where}: not an FMU (not a zip archive): {path}") from None
    except KeyError:
        raise UserError(f"{where}: not an FMU (no modelDescription.xml): {path}") from None
    except OSError as exc:
        raise UserError(f"{where}: cannot read the FMU ({exc.strerror or exc}): {path}") from None
    except Exception as exc:  # lxml and fmpy raise many types for a broken description
        message = " ".join(str(exc).split())
        raise UserError(f"{where}: not a valid FMU ({message}): {path}") from None
    version = str(md.fmiVersion)
    if not version.startswith(("2.", "3.")):
        raise UserError(f"{where}: FMI version {version} is not supported (expected 2.0 or "
                        f"3.0): {path}")
    fmi3 = version.startswith("3.")
    if md.coSimulation is None:
        raise UserError(f"{where}: the FMU does not support co-simulation: {path}")
    variables = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        kind, fmi_type = _master_type(v, fmi3)
        try:
            start = _start_value(v, kind)
        except ValueError:
            raise UserError(f"{where}: not a valid FMU (variable {v.name!r}: start value "
                            f"{v.start!r} is not a {fmi_type or kind}): {path}") from None
        variables[v.name] = ModelVariable(v.name, int(v.valueReference), kind,
                                          v.causality or "local", v.variability or "continuous",
                                          start, unit, fmi_type)
    if period_parameter is not None:
        var = variables.get(period_parameter)
        if var is None or var.type != "Real" or var.causality != "parameter":
            raise UserError(f"{where}: the FMU's SampledData annotation names "
                            f"{period_parameter!r}, which is not a Real parameter: {path}")
    units = {}
    for unit in md.unitDefinitions or []:
        base = unit.baseUnit
        units[unit.name] = {key: float(getattr(base, key)) for key in BASE_UNIT_ATTRIBUTES
                            if base is not None and getattr(base, key, None)} \
            if base is not None else {}
    experiment = md.defaultExperiment
    step = float(experiment.stepSize) if experiment is not None and experiment.stepSize \
        else None
    return FmuDescription(path=Path(path), guid=md.guid, model_name=md.modelName,
                          model_identifier=md.coSimulation.modelIdentifier,
                          variables=variables, default_step=step,
                          sample_period_parameter=period_parameter, units=units,
                          fmi_version="3.0" if fmi3 else "2.0")


__all__ = ["FmuResolver", "PathResolver", "read_fmu"]
