"""Build the three FMUs into ``build/fmus/`` with pythonfmu, cached by content hash.

Each FMU carries its own copy of the code it runs: ``models/`` and the adapters of ``fmus/``
are bundled in ``resources/`` as a package named ``quadcosim_fmu_<FMU name>_<hash>``.
pythonfmu FMUs share the host's interpreter and a module already in ``sys.modules`` is not
loaded again, so

* the content hash in the name makes the FMU import exactly the code it was built from, never
  a different copy that the host (or an FMU built from other sources) has already imported;
* the FMU name in it gives each FMU a package of its own: a package shared by the three would
  stay bound to the folder of whichever FMU was imported first, and break the others once a
  host removed that folder;
* the slave script imports every module of its package when the FMU is first instantiated,
  so that nothing is imported from an extracted folder afterwards: a host may free the
  instance, delete the folder and instantiate again from another extraction, of this FMU or
  of another one, in any order.

The slave script has the hash in its name for the same reason.

The FMU binary is the status shim of ``fmus/shim/`` (compiled here with the system C compiler
against the build interpreter's ``Python.h``) in front of pythonfmu's export library, so that
errors the slaves log are returned as fmi2Error, so that it serves fmi2GetReal/fmi2SetReal of
Real variables from the slave's values without entering Python (``fmus/base.py``), and so that
a host without Python loads the FMU: the shim then brings up the build's interpreter, which
``resources/quadcosim_python.txt`` describes (see ``fmus/shim/python_runtime.c`` and
docs/hosts.md). The models' C kernels (``models/native/``, :data:`KERNEL_SOURCES`) are
compiled here too, into one library, with the flags that keep them bit-identical to the
Python models (:data:`quadcosim.models.kernels.COMPILE_FLAGS`), into the bundle's ``models/``
where ``models/kernels.py`` loads them: the FMU carries them, whatever the host.
``documentation/index.html`` is generated from the model description (``fmus/docs.py``).
Only linux64 binaries are shipped: the shim and the kernels are built on this platform.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import io
import json
import py_compile
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from functools import cache
from pathlib import Path
from xml.etree import ElementTree

from ..errors import UserError
from ..fileio import write_bytes_atomic
from ..places import CHECKOUT, fmus_folder

FMUS_DIR = Path(__file__).resolve().parent
SHIM_DIR = FMUS_DIR / "shim"
SHIM_SOURCES = (SHIM_DIR / "fmi2_status_shim.c", SHIM_DIR / "python_runtime.c")
SHIM_HEADER = SHIM_DIR / "python_runtime.h"
# Describes an interpreter (run at build time, and by the shim for QUADCOSIM_FMU_PYTHON)
PYTHON_PROBE = SHIM_DIR / "python_environment.py"
ADAPTER_FILES = ("variables.py", "base.py", "plant_fmu.py", "esspc_fmu.py", "hinf_fmu.py",
                 "wind_fmu.py")


#: The FMI standard's C headers (fmi2*.h, fmi3*.h), as the Modelica Association publishes them.
FMI_HEADERS = FMUS_DIR / "include"
#: Where the project's FMUs are built unless told otherwise
#: (:func:`quadcosim.places.fmus_folder`: ``build/fmus/`` of a checkout).
DEFAULT_OUT = fmus_folder()

# FMU name -> adapter module (in fmus/)
FMUS = {
    "QuadrotorPlant": "plant_fmu",
    "ESSPCController": "esspc_fmu",
    "HinfAttitudeController": "hinf_fmu",
    "WindDisturbance": "wind_fmu",
}
BUILD_INFO = "resources/quadcosim_build.json"
# Names in resources/ that python_runtime.h expects
PYTHON_RECORD = "resources/quadcosim_python.txt"
PYTHON_PROBE_MEMBER = "resources/quadcosim_python_environment.py"
DOCUMENTATION = "documentation/index.html"

# The slave script pythonfmu loads. pythonfmu 0.7's loader (findClass) imports this module
# once per process and then, at every instantiation, executes the file of the FMU being
# instantiated again in the module's namespace and releases a reference to that namespace
# which it never took (Py_DECREF of the borrowed PyModule_GetDict). Without the extra reference
# taken here, the namespace is freed on the first instantiation and a second instance of the
# FMU in the same process fails ("module has no attribute ..."), or worse. One reference per
# execution balances the release exactly (tested by instantiating an FMU many times in one
# process).
#
# Every module of the bundle is imported here, at the first instantiation: afterwards the
# imports of a later instantiation, wherever its folder, are found in sys.modules.
#
# pythonfmu also puts the FMU's resources/ first on the host's sys.path at every
# instantiation; the script takes it out again once its own imports are done, so that the
# host does not import other modules (pythonfmu's copy shipped in resources/, for one) from
# inside an FMU.
SCRIPT_TEMPLATE = '''"""FMU entry point: {name}, quadcosim code bundled in resources/{package}/."""
import ctypes as _ctypes
import importlib as _importlib
import os as _os
import sys as _sys

_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))

for _module in {modules!r}:
    _importlib.import_module(_module)
from {package}.fmus.{module} import {name}  # noqa: E402,F401

_resources = _os.path.dirname(_os.path.abspath(__file__))
if _os.path.basename(_resources) == "resources":  # in an FMU (not in pythonfmu's builder)
    _sys.path[:] = [p for p in _sys.path if _os.path.abspath(p or ".") != _resources]
'''


def bundle_package(name: str, digest: str) -> str:
    """The name of the package that FMU ``name`` built from sources ``digest`` carries.

    Parameters
    ----------
    name : str
        FMU name, a key of :data:`FMUS` (``QuadrotorPlant`` …).
    digest : str
        Content hash of the sources (:func:`content_hash`, 12 hex digits).

    Returns
    -------
    str
        ``quadcosim_fmu_<name>_<digest>`` (module docstring: why both are in it).
    """
    return f"quadcosim_fmu_{name}_{digest}"


def _models_dir() -> Path:
    # models/ is a sibling of fmus/ in the source tree; installed, both are sub-packages
    from .. import models

    return Path(models.__file__).resolve().parent


#: The models' C kernels in models/native/, compiled into one library (as pyproject.toml's
#: ``sources`` of ``quadcosim.models._kernels``); their headers are there too.
KERNEL_SOURCES = ("quadrotor_kernels.c", "wind_kernel.c", "trajectory_kernel.c",
                  "esspc_kernel.c")


def _kernel_sources() -> list[Path]:
    return [_models_dir() / "native" / name for name in KERNEL_SOURCES]


def source_files() -> list[Path]:
    """Every file whose content goes into the FMUs, and this build procedure itself."""
    files = sorted(_models_dir().glob("*.py")) + [FMUS_DIR / f for f in ADAPTER_FILES]
    documentation = sorted((FMUS_DIR / "documentation").glob("*.html"))
    headers = sorted((_models_dir() / "native").glob("*.h"))
    return files + [*_kernel_sources(), *headers, *SHIM_SOURCES, SHIM_HEADER, PYTHON_PROBE,
                    FMUS_DIR / "docs.py", Path(__file__).resolve(), *documentation]


@cache
def python_environment() -> str:
    """The description of the build interpreter that the FMUs record (``PYTHON_RECORD``):
    what ``fmus/shim/python_environment.py`` prints when this interpreter runs it."""
    done = subprocess.run([sys.executable, str(PYTHON_PROBE)], capture_output=True, text=True)
    if done.returncode != 0:
        raise UserError(f"{PYTHON_PROBE}: describing the build interpreter {sys.executable} "
                        f"failed: {done.stderr.strip()}")
    return done.stdout


def content_hash() -> str:
    """SHA-256 over the bundled sources, the shim, the pythonfmu version and the recorded
    build interpreter (hex, 12 chars)."""
    digest = hashlib.sha256()
    for path in source_files():
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    digest.update(importlib.metadata.version("pythonfmu").encode())
    digest.update(python_environment().encode())
    return digest.hexdigest()[:12]


def built_hash(fmu: Path) -> str | None:
    """The content hash recorded in an FMU built here, or None.

    Parameters
    ----------
    fmu : path
        An ``.fmu`` file.

    Returns
    -------
    str or None
        The ``content_hash`` of its ``resources/quadcosim_build.json``; None when the file is
        missing, not a zip archive or has no such record.
    """
    try:
        with zipfile.ZipFile(fmu) as zf:
            return json.loads(zf.read(BUILD_INFO))["content_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _pythonfmu_library() -> Path:
    """pythonfmu's linux64 export library, from the *installed* distribution.

    Not from ``pythonfmu.__file__``: once a pythonfmu FMU has been instantiated in this
    process, ``pythonfmu`` may be the copy an FMU carries in its resources/, which has no
    binaries (pythonfmu's own builder then silently builds an FMU without one).
    """
    library = Path(importlib.metadata.distribution("pythonfmu").locate_file(
        "pythonfmu/resources/binaries/linux64/libpythonfmu-export.so"))
    if not library.is_file():
        raise UserError(f"{library}: pythonfmu's linux64 export library is missing; "
                        "reinstall pythonfmu")
    return library


def _prebuilt(name: str) -> Path:
    """The library ``pip install`` built as the extension ``name`` of this package."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    path = {"_shim": FMUS_DIR, "_kernels": _models_dir()}[name] / f"{name}{suffix}"
    if not path.is_file():
        raise UserError(f"{path} is missing: reinstall quadcosim (its wheel carries the "
                        "compiled status shim and kernels)")
    return path


def _compiler() -> str:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise UserError("building the FMUs needs a C compiler for the status shim "
                        f"({SHIM_SOURCES[0]}) and the models' kernels "
                        f"({_kernel_sources()[0].parent}): install gcc")
    return compiler


def _compile(command: list[str], folder: Path) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise UserError(f"{folder}: C compilation failed: {done.stderr.strip()}")


def _compile_shim(work: Path) -> Path:
    """The status shim: compiled from fmus/shim/ in a checkout, else the wheel's."""
    if CHECKOUT is None:  # an installed wheel
        return _prebuilt("_shim")
    compiler = _compiler()
    python_include = Path(sysconfig.get_paths()["include"])
    if not (python_include / "Python.h").is_file():
        raise UserError(f"building the FMUs needs the C headers of this Python "
                        f"({python_include}/Python.h) for {SHIM_SOURCES[1].name}: install "
                        f"the python{sys.version_info[0]}.{sys.version_info[1]}-dev package")
    out = work / "shim.so"
    _compile([compiler, "-O2", "-shared", "-fPIC", "-Wall", f"-I{FMI_HEADERS}",
              f"-I{python_include}", "-o", str(out), *map(str, SHIM_SOURCES), "-ldl",
              "-pthread"], SHIM_DIR)
    return out


def _compile_kernels(work: Path) -> Path:
    """The models' kernel library, as ``pip install`` builds it (plain C, no Python API):
    compiled from models/native/ in a checkout, else the wheel's."""
    from ..models.kernels import COMPILE_FLAGS

    if CHECKOUT is None:  # an installed wheel
        return _prebuilt("_kernels")
    out = work / "kernels.so"
    sources = _kernel_sources()
    _compile([_compiler(), "-shared", "-fPIC", "-Wall", *COMPILE_FLAGS, "-o", str(out),
              *map(str, sources), "-lm"], sources[0].parent)
    return out


def _bundle(work: Path, package: str, kernels: Path) -> list[str]:
    """Copy models/ (with its kernel library) and the adapters into ``work/<package>`` with
    relative imports intact; return the names of its modules."""
    from ..models.kernels import LIBRARY

    root = work / package
    (root / "models").mkdir(parents=True)
    (root / "fmus").mkdir()
    (root / "__init__.py").write_text(f'"""quadcosim code bundled in an FMU ({package})."""\n')
    shutil.copy2(kernels, root / "models" / LIBRARY.name)
    modules = []
    for path in sorted(_models_dir().glob("*.py")):
        shutil.copy2(path, root / "models" / path.name)
        modules.append(f"{package}.models" + ("" if path.stem == "__init__" else f".{path.stem}"))
    (root / "fmus" / "__init__.py").write_text('"""FMU adapters."""\n')
    modules.append(f"{package}.fmus")
    for name in ADAPTER_FILES:
        shutil.copy2(FMUS_DIR / name, root / "fmus" / name)
        modules.append(f"{package}.fmus.{Path(name).stem}")
    # the bundle has no quadcosim.errors / fileio: the adapters do not import them
    return modules


def _build_one(name: str, module: str, work: Path, shim: Path, kernels: Path,
               digest: str) -> bytes:
    from pythonfmu.builder import FmuBuilder

    package = bundle_package(name, digest)
    modules = _bundle(work, package, kernels)
    script = work / f"{module}_{digest}.py"
    script.write_text(SCRIPT_TEMPLATE.format(name=name, package=package, module=module,
                                             modules=tuple(modules)))
    dest = work / "out"
    saved_path = list(sys.path)
    try:
        fmu = FmuBuilder.build_FMU(script, dest=dest, project_files=[work / package],
                                   canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    finally:
        sys.path[:] = saved_path
        for mod in [m for m in sys.modules if m == package or m.startswith(package + ".")
                    or m == script.stem]:
            del sys.modules[mod]  # the build imports the bundle; do not leave it in the host
    return _repackage(Path(fmu), name, shim, digest)


def _repackage(fmu: Path, name: str, shim: Path, digest: str) -> bytes:
    """Put in the status shim and pythonfmu's library (linux64 only: the platform the shim is
    built for), the bytecode of the bundled modules, the build interpreter's description and
    the documentation, record the build info."""
    from .docs import fmu_documentation

    out = io.BytesIO()
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            if item.filename.startswith(("binaries/", "documentation/")):
                continue
            if "__pycache__" in item.filename:
                continue
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                guid = ElementTree.fromstring(data).get("guid")
            dst.writestr(item, data)
            if item.filename.startswith("resources/") and item.filename.endswith(".py"):
                dst.writestr(importlib.util.cache_from_source(item.filename),
                             _checked_hash_pyc(data, item.filename))
        dst.write(_pythonfmu_library(), "binaries/linux64/pythonfmu-export.so")
        dst.write(shim, f"binaries/linux64/{name}.so")
        dst.writestr(PYTHON_RECORD, python_environment())
        dst.write(PYTHON_PROBE, PYTHON_PROBE_MEMBER)
        dst.writestr(DOCUMENTATION, fmu_documentation(fmu, python_environment()))
        info = {"content_hash": digest, "fmu": name, "guid": guid,
                "quadcosim_version": _version(),
                "pythonfmu_version": importlib.metadata.version("pythonfmu"),
                "sources": [p.name for p in source_files()]}
        dst.writestr(BUILD_INFO, json.dumps(info, indent=2) + "\n")
    return out.getvalue()


def _checked_hash_pyc(source: bytes, name: str) -> bytes:
    """The bytecode of a bundled module as a checked-hash .pyc (PEP 552): valid for exactly
    this source whatever the file times an extraction gives, so that an FMU's modules are not
    compiled again in every process that extracts it (an interpreter of another version
    ignores the file and compiles the source)."""
    with tempfile.TemporaryDirectory(prefix="quadcosim_pyc_") as tmp:
        path, pyc = Path(tmp) / "module.py", Path(tmp) / "module.pyc"
        path.write_bytes(source)
        py_compile.compile(str(path), cfile=str(pyc), dfile=name, doraise=True,
                           invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
        return pyc.read_bytes()


def _version() -> str:
    from .. import __version__

    return __version__


def fmu_paths(out_dir: Path = DEFAULT_OUT) -> dict[str, Path]:
    """Where :func:`build_all` puts the FMUs (whether they exist or not).

    Parameters
    ----------
    out_dir : path
        The build folder.

    Returns
    -------
    dict
        FMU name → ``out_dir/<FMU name>.fmu``.
    """
    return {name: Path(out_dir) / f"{name}.fmu" for name in FMUS}


def build_all(out_dir: Path = DEFAULT_OUT, force: bool = False,
              log=None) -> dict[str, Path]:
    """Build the three FMUs into ``out_dir`` unless they are up to date.

    Parameters
    ----------
    out_dir : path
        Destination folder; created if needed.
    force : bool
        Rebuild even when the recorded content hash matches.
    log : callable, optional
        Called with one line per FMU (built or up to date).

    Returns
    -------
    dict
        FMU name → path of the ``.fmu`` file.
    """
    out_dir = Path(out_dir)
    digest = content_hash()
    paths = fmu_paths(out_dir)
    stale = {n: p for n, p in paths.items() if force or built_hash(p) != digest}
    for name in set(paths) - set(stale):
        if log:
            log(f"{paths[name]} is up to date ({digest})")
    if not stale:
        return paths
    with tempfile.TemporaryDirectory(prefix="quadcosim_build_") as tmp:
        work = Path(tmp)
        shim, kernels = _compile_shim(work), _compile_kernels(work)
        for name, path in stale.items():
            write_bytes_atomic(path, _build_one(name, FMUS[name], work / name, shim, kernels,
                                                digest))
            if log:
                log(f"built {path} ({digest})")
    return paths
