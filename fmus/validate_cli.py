"""``quadcosim validate [FMU ...]``: FMPy's validation plus quadcosim's own checks.

Our checks, on top of ``fmpy.validation.validate_fmu`` (schema, names, model structure, start
values, causality/variability, units):

* every variable has a description, and every Real variable a unit;
* output dependencies refer only to inputs, initial-unknown dependencies only to inputs and
  parameters;
* the archive is a zip with a model description and a binary for this platform
  (``binaries/linux64/``, FMI 3.0 ``binaries/x86_64-linux/``);
* an FMU built by quadcosim carries the GUID (FMI 3.0: instantiation token) it was built with
  (``resources/quadcosim_build.json``): a model description whose GUID differs was swapped or
  edited;
* the FMU instantiates, initialises with its start values and takes one step of its default
  step size with status OK (a runtime smoke test; FMI 2.0 and FMI 3.0 FMUs alike). **This
  runs the FMU's code** (an FMU is a program: validate only FMUs you would run);
  ``--no-run`` makes only the static checks.

Exit code 0 when no FMU has a problem, 1 otherwise; bad arguments exit 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from ..places import fmus_folder


def archive_checks(path: Path) -> tuple[list[str], object]:
    """The checks that need no model description parser's success: (problems, description).

    Parameters
    ----------
    path : Path
        The ``.fmu`` file.
    """
    import json
    import zipfile

    from fmpy import read_model_description

    from .build import BUILD_INFO

    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            recorded = json.loads(archive.read(BUILD_INFO)) if BUILD_INFO in names else {}
    except zipfile.BadZipFile:
        return ["not an FMU: not a zip archive"], None
    except (OSError, ValueError) as exc:
        return [f"cannot read the archive: {' '.join(str(exc).split())}"], None
    if "modelDescription.xml" not in names:
        return ["not an FMU: no modelDescription.xml"], None
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # lxml and fmpy raise many types for a broken description
        return [f"modelDescription.xml cannot be read: {' '.join(str(exc).split())}"], None
    problems = []
    if md.coSimulation is None:
        problems.append("no CoSimulation interface")
    else:
        platform = "x86_64-linux" if md.fmiVersion.startswith("3") else "linux64"
        binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}.so"
        if binary not in names:
            problems.append(f"no binary for this platform ({binary})")
    built_with = recorded.get("guid") or recorded.get("instantiation_token")
    if built_with and built_with != md.guid:
        problems.append(f"the GUID of modelDescription.xml ({md.guid}) is not the one the FMU "
                        f"was built with ({built_with}): the description was replaced "
                        f"or edited")
    return problems, md


def model_checks(path: Path, run: bool = True, md=None) -> list[str]:
    """quadcosim's checks of one FMU (see module docstring); a list of problems.

    Parameters
    ----------
    path : Path
        The ``.fmu`` file (it passed FMPy's validation).
    run : bool
        Also the runtime smoke test, which runs the FMU's code.
    md : fmpy.model_description.ModelDescription, optional
        Its model description, when the caller has read it already.
    """
    if md is None:
        from fmpy import read_model_description

        md = read_model_description(str(path))
    problems = []
    for v in md.modelVariables:
        if not v.description:
            problems.append(f'variable "{v.name}" has no description')
        if v.type in ("Real", "Float64") and not (v.unit or (v.declaredType
                                                             and v.declaredType.unit)):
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
    if run:
        problems += _smoke_test(path, md)
    return problems


def _smoke_test(path: Path, md) -> list[str]:
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    step = md.defaultExperiment.stepSize if md.defaultExperiment else None
    if not step:
        return ["the FMU has no DefaultExperiment stepSize"]
    unzipped = extract(str(path))
    fmu = None
    try:
        fmi3 = md.fmiVersion.startswith("3")
        fmu = (FMU3Slave if fmi3 else FMU2Slave)(
            guid=md.guid, unzipDirectory=unzipped,
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="validate")
        fmu.instantiate()
        if fmi3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, float(step))
        fmu.terminate()
    except Exception as exc:  # FMPy raises on any status other than OK/warning
        return [f"runtime smoke test failed: {' '.join(str(exc).split())}"]
    finally:
        if fmu is not None and fmu.component is not None:
            fmu.freeInstance()
    return []


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = ("Check FMUs: FMPy's validation, quadcosim's checks and a runtime smoke "
                          "test that instantiates and steps each FMU — that runs the FMU's "
                          "code; --no-run makes only the static checks.")
    parser.add_argument("fmus", nargs="*", type=Path, metavar="FMU",
                        help=f"FMU files (default: the project's FMUs in {fmus_folder()}, "
                             "built if needed)")
    parser.add_argument("--no-run", action="store_true",
                        help="static checks only: do not load or step the FMU (its code)")


def main(args: argparse.Namespace) -> int:
    from fmpy.validation import validate_fmu

    from .build import build_all

    paths = args.fmus or list(build_all(fmus_folder()).values())
    for path in paths:
        if not path.is_file():
            raise UserError(f"{path}: no such FMU file")
    failed = 0
    for path in paths:
        problems, md = archive_checks(path)
        if md is not None and not problems:
            problems = validate_fmu(str(path))
            problems += [] if problems else model_checks(path, run=not args.no_run, md=md)
        if problems:
            failed += 1
            print(f"{path}: {len(problems)} problem(s)")
            for p in problems:
                print(f"  - {p}")
        else:
            what = "static checks" if args.no_run else "checks and a run"
            print(f"{path}: no problems (FMPy validation and quadcosim {what})")
    return 1 if failed else 0
