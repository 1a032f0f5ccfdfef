"""``quadcosim validate [FMU ...]``: FMPy's validation plus quadcosim's own checks.

Our checks, on top of ``fmpy.validation.validate_fmu`` (schema, names, model structure, start
values, causality/variability, units):

* every variable has a description, and every Real variable a unit;
* output dependencies refer only to inputs, initial-unknown dependencies only to inputs and
  parameters;
* the FMU instantiates, initialises with its start values and takes one step of its default
  step size with status fmi2OK (a runtime smoke test).

Exit code 0 when no FMU has a problem, 1 otherwise; bad arguments exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from .build import DEFAULT_OUT, build_all


def model_checks(path: Path) -> list[str]:
    """quadcosim's checks of one FMU (see module docstring); a list of problems."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    problems = []
    for v in md.modelVariables:
        if not v.description:
            problems.append(f'variable "{v.name}" has no description')
        if v.type == "Real" and not (v.unit or (v.declaredType and v.declaredType.unit)):
            problems.append(f'Real variable "{v.name}" has no unit')
    for unknown in md.outputs:
        for dep in unknown.dependencies or []:
            if dep.causality != "input":
                problems.append(f'output "{unknown.variable.name}" depends on "{dep.name}", '
                                f"which is not an input")
    for unknown in md.initialUnknowns:
        for dep in unknown.dependencies or []:
            if dep.causality not in ("input", "parameter"):
                problems.append(f'initial unknown "{unknown.variable.name}" depends on '
                                f'"{dep.name}", which is neither an input nor a parameter')
    problems += _smoke_test(path, md)
    return problems


def _smoke_test(path: Path, md) -> list[str]:
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    step = md.defaultExperiment.stepSize if md.defaultExperiment else None
    if not step:
        return ["the FMU has no DefaultExperiment stepSize"]
    unzipped = extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="validate")
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, float(step))
        fmu.terminate()
    except Exception as exc:  # FMPy raises on any status other than OK/warning
        return [f"runtime smoke test failed: {exc}"]
    finally:
        fmu.freeInstance()
    return []


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmus", nargs="*", type=Path, metavar="FMU",
                        help=f"FMU files (default: the project's FMUs in {DEFAULT_OUT}, "
                             "built if needed)")


def main(args: argparse.Namespace) -> int:
    from fmpy.validation import validate_fmu

    paths = args.fmus or list(build_all(DEFAULT_OUT).values())
    for path in paths:
        if not path.is_file():
            raise UserError(f"{path}: no such FMU file")
    failed = 0
    for path in paths:
        problems = validate_fmu(str(path))
        problems += [] if problems else model_checks(path)
        if problems:
            failed += 1
            print(f"{path}: {len(problems)} problem(s)")
            for p in problems:
                print(f"  - {p}")
        else:
            print(f"{path}: no problems (FMPy validation and quadcosim checks)")
    return 1 if failed else 0
