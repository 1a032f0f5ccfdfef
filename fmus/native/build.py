"""Build the native FMUs: for each FMU with a ``model.c`` here and each FMI version, an
``.fmu`` that needs nothing but the C runtime.

Each FMU is first staged as a folder under ``<out>/generated/fmi2|fmi3/<FMU>/``, exactly as it
is zipped:

* ``sources/``: the generated ``config.h``, ``model.c``, the layers (``instance.c``,
  ``fmi2Functions.c`` or ``fmi3Functions.c``, ``model.h``, ``libm_calls.h``), the kernels
  (``models/native/quadrotor_kernels.c`` copied as ``quadrotor_kernels.inc``, which ``model.c``
  includes: a tool that compiles every ``.c`` of the folder does not compile it twice) and the
  FMI headers (the standard's, vendored in ``fmus/include/``); FMI 3.0 adds
  ``buildDescription.xml``, FMI 2.0 lists the files in the model description's
  ``<SourceFiles>``;
* ``binaries/``: ``linux64`` (FMI 3.0: ``x86_64-linux``), compiled from that ``sources/``
  folder by the command :func:`compile_command` gives, run in it, so that the sources alone
  give the same binary; ``win64`` (``x86_64-windows``) cross-compiled the same way with
  mingw-w64 (Debian's ``gcc-mingw-w64-x86-64``) when it is installed, linked statically
  against the compiler's runtime so that it needs no DLL beyond Windows' own;
* ``modelDescription.xml``, ``documentation/index.html`` and ``resources/quadcosim_build.json``
  (content hash, FMI version, platforms).

The folder is zipped with fixed file times: the same sources give the same ``.fmu``. A build
is skipped when the FMU's recorded content hash (:func:`content_hash`: the generated files,
the sources, the compilers' versions) is that of the sources.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import tempfile
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ...errors import UserError
from ...fileio import write_bytes_atomic
from ...places import build_folder, fmus_folder
from ..variables import INTERFACES, Interface
from . import generate
from .documentation import fmu_documentation

NATIVE_DIR = Path(__file__).resolve().parent
SRC_DIR = NATIVE_DIR / "src"
INCLUDE_DIR = NATIVE_DIR / "include"
#: The models' C kernels each FMU includes (in ``models/native/``), copied into ``sources/``
#: as ``<name>.inc``, with the headers of ``models/native/`` they include.
NATIVE_FMUS = {
    "QuadrotorPlant": ("quadrotor_kernels.c",),
    "HinfAttitudeController": ("quadrotor_kernels.c",),
    "WindDisturbance": ("wind_kernel.c",),
    "ESSPCController": ("trajectory_kernel.c", "esspc_kernel.c"),
}
#: The FMU whose kernel solves QPs with DAQP, compiled from the daqp source distribution's
#: ``csrc/`` (MIT; the version of the installed daqp package, which the Python model uses).
DAQP_FMU = "ESSPCController"
#: A daqp source distribution (.tar.gz) to take instead of downloading one.
DAQP_ENVIRONMENT = "QUADCOSIM_DAQP_SDIST"
_LOCAL_INCLUDE = re.compile(rb'^\s*#\s*include\s+"([^"]+)"', re.M)
#: The files of ``sources/`` a tool compiles, per FMI version (model.c includes the rest).
COMPILED = {"2.0": ("fmi2Functions.c", "instance.c", "model.c"),
            "3.0": ("fmi3Functions.c", "instance.c", "model.c")}
_HEADERS = {"2.0": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
            "3.0": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
#: binaries/ folder per FMI version and platform
PLATFORM_FOLDERS = {("2.0", "linux"): "linux64", ("3.0", "linux"): "x86_64-linux",
                    ("2.0", "windows"): "win64", ("3.0", "windows"): "x86_64-windows"}
WINDOWS_COMPILER = "x86_64-w64-mingw32-gcc"
BUILD_INFO = "resources/quadcosim_build.json"
DOCUMENTATION = "documentation/index.html"
#: Flags of both compilers besides the target's: C99, optimised, and (Linux) only the FMI
#: functions exported; the models' floats need no flag (model.h, libm_calls.h).
C_FLAGS = ("-std=c99", "-O2")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


#: Where the native FMUs are built unless told otherwise: beside the pythonfmu FMUs, in
#: ``native/`` of :func:`quadcosim.places.fmus_folder` (``build/fmus/native/`` of a checkout).
DEFAULT_OUT = fmus_folder() / "native"
#: Where DAQP's source distribution is kept and unpacked: ``daqp/`` of the same folder.
DAQP_CACHE = build_folder() / "daqp"


def _installed_version(distribution: str) -> str | None:
    """The version of the installed ``distribution`` (whose top-level module has its name),
    or None when it is not installed.

    Read from the ``<name>-<version>.dist-info`` folder beside the module, as pip installs a
    wheel; else from :func:`importlib.metadata.version`. The first way imports nothing: the
    second imports ``importlib.metadata`` and the e-mail parser it reads metadata with,
    ≈ 0.025 s of every native run (the build check calls this).
    """
    import importlib.util

    spec = importlib.util.find_spec(distribution)
    if spec is None:
        return None
    if spec.origin:  # site-packages/<name>.so, or site-packages/<name>/__init__.py
        folder = Path(spec.origin).parent
        if spec.submodule_search_locations is not None:
            folder = folder.parent
        found = sorted(folder.glob(f"{distribution}-*.dist-info"))
        if len(found) == 1:
            return found[0].name[len(distribution) + 1:-len(".dist-info")]
    import importlib.metadata

    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


def daqp_sources(cache: Path = DAQP_CACHE, log=None) -> Path | None:
    """The unpacked daqp source distribution whose ``csrc/`` the E-SSPC FMU compiles: that of
    the installed daqp version, from ``$QUADCOSIM_DAQP_SDIST`` (a ``.tar.gz``), else from
    ``cache``, else downloaded there with pip (``pip download --no-binary :all: --no-deps``).

    Parameters
    ----------
    cache : path
        Where the archive and its ``csrc/`` are kept.
    log : callable, optional
        Told when the sources are downloaded or cannot be had.

    Returns
    -------
    Path or None
        The folder holding ``csrc/`` and ``LICENSE``; None when no source distribution can be
        had (offline): the E-SSPC FMU then carries no QP solver and refuses the constrained
        mode.

    Raises
    ------
    UserError
        ``$QUADCOSIM_DAQP_SDIST`` names no file, or the archive is not the installed version's
        source distribution.
    """
    import sys
    import tarfile

    version = _installed_version("daqp")
    if version is None:
        if log:
            log("the daqp package is not installed: the native E-SSPC gets no QP solver")
        return None
    folder = Path(cache) / f"daqp-{version}"
    if (folder / "csrc" / "src").is_dir():
        return folder
    Path(cache).mkdir(parents=True, exist_ok=True)
    given = os.environ.get(DAQP_ENVIRONMENT)
    if given:
        archive = Path(given)
        if not archive.is_file():
            raise UserError(f"${DAQP_ENVIRONMENT} = {given}: no such file (expected daqp "
                            f"{version}'s source distribution, daqp-{version}.tar.gz)")
    else:
        archive = Path(cache) / f"daqp-{version}.tar.gz"
    if not archive.is_file():
        if log:
            log(f"downloading the daqp {version} source distribution (its csrc/ for the native "
                f"E-SSPC) into {cache}")
        # into a folder of this build's own, then renamed: a build that runs at the same
        # time (another command, another test worker) never reads a half-written archive
        with tempfile.TemporaryDirectory(prefix=".daqp-download.", dir=cache) as download:
            done = subprocess.run([sys.executable, "-m", "pip", "download", "--quiet",
                                   "--no-deps", "--no-binary", ":all:", f"daqp=={version}",
                                   "-d", download], capture_output=True, text=True,
                                  timeout=600)
            fetched = Path(download) / archive.name
            if done.returncode != 0 or not fetched.is_file():
                if log:
                    log(f"no daqp {version} source distribution "
                        f"({done.stderr.strip()[-200:]}): the native E-SSPC gets no QP solver")
                return None
            os.replace(fetched, archive)
    # unpacked the same way, so that csrc/src/ is there whole or not at all
    staging = Path(tempfile.mkdtemp(prefix=f".daqp-{version}.", dir=cache))
    try:
        try:
            with tarfile.open(archive) as tar:
                top = f"daqp-{version}/"
                for member in tar.getmembers():
                    name = member.name
                    if member.isfile() and name.startswith(top) and ".." not in name and \
                            (name.startswith(top + "csrc/") or name == top + "LICENSE"):
                        target = staging / name[len(top):]
                        target.parent.mkdir(parents=True, exist_ok=True)
                        target.write_bytes(tar.extractfile(member).read())
        except (OSError, tarfile.TarError) as exc:
            raise UserError(f"{archive}: not a readable source distribution ({exc})") from exc
        if not (staging / "csrc" / "src").is_dir():
            raise UserError(f"{archive}: holds no daqp-{version}/csrc/src/ (expected daqp "
                            f"{version}'s source distribution, the installed version)")
        try:
            os.replace(staging, folder)
        except OSError:  # another build unpacked the same archive there first
            pass
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def compiled_files(name: str, fmi_version: str, daqp: Path | None = None) -> tuple[str, ...]:
    """The files of FMU ``name``'s ``sources/`` that a tool compiles: the layer, the core and
    ``model.c``, and for the E-SSPC DAQP's sources when ``daqp`` (:func:`daqp_sources`) has
    them.

    Parameters
    ----------
    name : str
        A key of :data:`NATIVE_FMUS`.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    daqp : path or None
        The unpacked daqp source distribution.
    """
    files = COMPILED[fmi_version]
    if name == DAQP_FMU and daqp is not None:
        files += tuple(sorted(p.name for p in (daqp / "csrc" / "src").glob("*.c")))
    return files


@dataclass(frozen=True)
class Target:
    """One platform binary to build.

    Attributes
    ----------
    platform : str
        ``linux`` or ``windows``.
    compiler : str
        The path of its C compiler (``cc``, ``x86_64-w64-mingw32-gcc``).
    """

    platform: str
    compiler: str


def _models_native() -> Path:
    from ... import models

    return Path(models.__file__).resolve().parent / "native"


def _fmi_headers() -> Path:
    """The standard's FMI 2.0 and 3.0 headers, vendored once in ``fmus/include/`` (the status
    shim compiles against the same files)."""
    return Path(__file__).resolve().parents[1] / "include"


def compile_command(compiler: str, platform: str, fmi_version: str, output: str,
                    sources: tuple[str, ...] | None = None) -> list[str]:
    """The command that compiles an FMU's ``sources/`` into its binary, run in that folder.

    Parameters
    ----------
    compiler : str
        ``cc`` (or a path to it) for Linux, ``x86_64-w64-mingw32-gcc`` for Windows.
    platform : str
        ``linux`` or ``windows``.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``: which layer is compiled.
    output : str
        The binary to write (``QuadrotorPlant.so`` …).
    sources : tuple of str, optional
        The files to compile (:func:`compiled_files`; default: the layer, ``instance.c`` and
        ``model.c``).

    Returns
    -------
    list of str
        For Linux ``cc -std=c99 -O2 -fPIC -shared -fvisibility=hidden -o X.so
        fmiNFunctions.c instance.c model.c -lm``; for Windows the same without ``-fPIC
        -fvisibility=hidden`` and with ``-static-libgcc -Wl,--no-insert-timestamp`` (no
        runtime DLL, a reproducible file).
    """
    if platform == "linux":
        target = ["-fPIC", "-shared", "-fvisibility=hidden"]
    else:
        target = ["-shared", "-static-libgcc", "-Wl,--no-insert-timestamp"]
    return [compiler, *C_FLAGS, *target, "-o", output, *(sources or COMPILED[fmi_version]),
            "-lm"]


@cache
def _compiler_version(compiler: str) -> str:
    try:
        done = subprocess.run([compiler, "--version"], capture_output=True, text=True,
                              timeout=60)
    except OSError as exc:
        raise UserError(f"cannot run the C compiler {compiler}: {exc}") from None
    return done.stdout.splitlines()[0] if done.stdout else compiler


def targets() -> list[Target]:
    """The platforms this machine builds: Linux with the system C compiler (required), Windows
    with mingw-w64 when it is installed.

    Raises
    ------
    UserError
        No C compiler.
    """
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise UserError("building the native FMUs needs a C compiler: install gcc")
    found = [Target("linux", compiler)]
    windows = shutil.which(WINDOWS_COMPILER)
    if windows:
        found.append(Target("windows", windows))
    return found


def fmu_paths(out_dir: Path = DEFAULT_OUT) -> dict[tuple[str, str], Path]:
    """Where :func:`build_native` puts the FMUs (whether they exist or not).

    Parameters
    ----------
    out_dir : path
        The native build folder.

    Returns
    -------
    dict
        (FMU name, FMI version) → ``out_dir/fmi2/<name>.fmu`` or ``out_dir/fmi3/<name>.fmu``.
    """
    return {(name, version): Path(out_dir) / generate.short(version) / f"{name}.fmu"
            for version in generate.FMI_VERSIONS for name in NATIVE_FMUS}


def _sources(interface: Interface, fmi_version: str,
             daqp: Path | None = None) -> dict[str, bytes]:
    """File name → content of the FMU's ``sources/`` folder."""
    name = interface.name
    with_daqp = name == DAQP_FMU and daqp is not None
    defines = ("QC_WITH_DAQP",) if with_daqp else ()
    files = {"config.h": generate.config_header(interface, fmi_version, defines).encode(),
             "model.c": (NATIVE_DIR / name / "model.c").read_bytes(),
             "instance.c": (SRC_DIR / "instance.c").read_bytes(),
             COMPILED[fmi_version][0]: (SRC_DIR / COMPILED[fmi_version][0]).read_bytes(),
             "model.h": (INCLUDE_DIR / "model.h").read_bytes(),
             "libm_calls.h": (INCLUDE_DIR / "libm_calls.h").read_bytes()}
    for kernel in NATIVE_FMUS[name]:
        source = (_models_native() / kernel).read_bytes()
        files[Path(kernel).stem + ".inc"] = source
        for header in _LOCAL_INCLUDE.findall(source):  # DAQP's come from its sources
            if (_models_native() / header.decode()).is_file():
                files[header.decode()] = (_models_native() / header.decode()).read_bytes()
    for header in _HEADERS[fmi_version]:
        files[header] = (_fmi_headers() / header).read_bytes()
    if with_daqp:  # DAQP's sources flat beside ours (FMI 2.0 knows no include folder)
        for path in sorted((daqp / "csrc" / "src").glob("*.c")) + sorted(
                (daqp / "csrc" / "include").glob("*.h")):
            files[path.name] = path.read_bytes()
        files["LICENSE-daqp.txt"] = (daqp / "LICENSE").read_bytes()
    if fmi_version == "3.0":
        files["buildDescription.xml"] = generate.build_description(
            interface, compiled_files(name, fmi_version, daqp))
    return files


def content_hash(name: str, fmi_version: str, found: list[Target] | None = None,
                 daqp: Path | None = None) -> str:
    """SHA-256 (12 hex digits) of everything FMU ``name``'s ``.fmu`` for ``fmi_version`` is
    made of: its sources (generated and copied), model description, documentation fragment,
    this build procedure and the compilers' versions.

    Parameters
    ----------
    name : str
        A key of :data:`NATIVE_FMUS`.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    found : list of Target, optional
        The compilers (default: :func:`targets`).
    daqp : path or None
        The unpacked daqp source distribution (:func:`daqp_sources`), for the E-SSPC.
    """
    interface = INTERFACES[name]
    digest = hashlib.sha256()
    parts = sorted(_sources(interface, fmi_version, daqp).items())
    parts.append(("modelDescription.xml", generate.model_description(
        interface, fmi_version, compiled_files(name, fmi_version, daqp))))
    for module in ("build.py", "generate.py", "documentation.py"):
        parts.append((module, (NATIVE_DIR / module).read_bytes()))
    parts.append(("docs.py", (NATIVE_DIR.parent / "docs.py").read_bytes()))
    fragment = NATIVE_DIR.parent / "documentation" / f"{name}.html"
    parts.append((fragment.name, fragment.read_bytes()))
    for target in found if found is not None else targets():
        parts.append((target.platform, _compiler_version(target.compiler).encode()))
    for file_name, data in parts:
        digest.update(file_name.encode() + b"\0" + hashlib.sha256(data).digest())
    return digest.hexdigest()[:12]


def built_hash(fmu: Path) -> str | None:
    """The content hash recorded in a native FMU built here, or None (missing file, not a zip,
    no record).

    Parameters
    ----------
    fmu : path
        An ``.fmu`` file.
    """
    try:
        with zipfile.ZipFile(fmu) as zf:
            return json.loads(zf.read(BUILD_INFO))["content_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _compile(target: Target, fmi_version: str, sources: Path, binary: Path,
             files: tuple[str, ...]) -> None:
    command = compile_command(target.compiler, target.platform, fmi_version, binary.name, files)
    # our build also asks for every warning, as errors (warnings do not change the code)
    command[1:1] = ["-Wall", "-Wextra", "-Werror"]
    done = subprocess.run(command, cwd=sources, capture_output=True, text=True)
    if done.returncode != 0:
        raise UserError(f"{sources}: compiling the {target.platform} binary failed "
                        f"({' '.join(command)}): {done.stderr.strip()}")
    binary.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(sources / binary.name), binary)


def stage(name: str, fmi_version: str, folder: Path, found: list[Target],
          digest: str, daqp: Path | None = None) -> Path:
    """Write FMU ``name`` for ``fmi_version`` as a folder (module docstring) and compile it.

    Parameters
    ----------
    name : str
        A key of :data:`NATIVE_FMUS`.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    folder : path
        Where the FMU's tree goes (emptied first).
    found : list of Target
        The platforms to compile.
    digest : str
        The content hash to record.
    daqp : path or None
        The unpacked daqp source distribution, for the E-SSPC (:func:`daqp_sources`).

    Returns
    -------
    Path
        ``folder``.
    """
    interface = INTERFACES[name]
    if folder.exists():
        shutil.rmtree(folder)
    sources = folder / "sources"
    sources.mkdir(parents=True)
    files = compiled_files(name, fmi_version, daqp)
    for file_name, data in _sources(interface, fmi_version, daqp).items():
        (sources / file_name).write_bytes(data)
    (folder / "modelDescription.xml").write_bytes(
        generate.model_description(interface, fmi_version, files))
    platforms = []
    for target in found:
        extension = ".so" if target.platform == "linux" else ".dll"
        platform_folder = PLATFORM_FOLDERS[(fmi_version, target.platform)]
        _compile(target, fmi_version, sources,
                 folder / "binaries" / platform_folder / f"{name}{extension}", files)
        platforms.append(platform_folder)
    (folder / "documentation").mkdir()
    (folder / DOCUMENTATION).write_text(fmu_documentation(folder), encoding="utf-8")
    (folder / "resources").mkdir()
    info = {"content_hash": digest, "fmu": name, "flavour": "native",
            "fmi_version": fmi_version,
            "instantiation_token": generate.instantiation_token(interface, fmi_version),
            "platforms": platforms, "compilers": [_compiler_version(t.compiler) for t in found],
            "daqp": daqp.name if name == DAQP_FMU and daqp is not None else None}
    (folder / BUILD_INFO).write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    return folder


def pack(folder: Path) -> bytes:
    """The ``.fmu`` (zip) of a staged FMU folder, its members in sorted order with fixed
    times.

    Parameters
    ----------
    folder : path
        A folder written by :func:`stage`.
    """
    import io

    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(folder).as_posix(), _ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())
    return out.getvalue()


def build_native(out_dir: Path = DEFAULT_OUT, force: bool = False, log=None,
                 versions: tuple[str, ...] = generate.FMI_VERSIONS
                 ) -> dict[tuple[str, str], Path]:
    """Build every native FMU for FMI 2.0 and FMI 3.0 into ``out_dir`` unless up to date.

    Parameters
    ----------
    out_dir : path
        Destination: ``out_dir/fmi2/*.fmu`` and ``out_dir/fmi3/*.fmu``, the staged folders in
        ``out_dir/generated/``.
    force : bool
        Rebuild even when the recorded content hash matches.
    log : callable, optional
        Called with one line per FMU (built or up to date), and once if no Windows compiler
        was found.
    versions : tuple of str
        The FMI versions to build (default both, ``"2.0"`` and ``"3.0"``): a run of one
        flavour checks only its own four FMUs.

    Returns
    -------
    dict
        (FMU name, FMI version) → path of the ``.fmu`` file, for the FMI ``versions``.
    """
    unknown = sorted(set(versions) - set(generate.FMI_VERSIONS))
    if unknown:
        raise ValueError(f"FMI versions {unknown}: expected some of {generate.FMI_VERSIONS}")
    out_dir = Path(out_dir)
    found = targets()
    if log and not any(t.platform == "windows" for t in found):
        log(f"{WINDOWS_COMPILER} not found: the native FMUs get no Windows binary "
            "(install Debian's gcc-mingw-w64-x86-64)")
    daqp = daqp_sources(log=log) if DAQP_FMU in NATIVE_FMUS else None
    paths = {key: path for key, path in fmu_paths(out_dir).items() if key[1] in versions}
    stale = {}
    for (name, version), path in paths.items():
        digest = content_hash(name, version, found, daqp)
        if force or built_hash(path) != digest:
            stale[name, version] = digest
        elif log:
            log(f"{path} is up to date ({digest})")
    for target in found:  # once, before the threads (functools.cache is not a lock)
        _compiler_version(target.compiler)

    def build_one(key: tuple[str, str]) -> None:
        name, version = key
        final = out_dir / "generated" / generate.short(version) / name
        final.parent.mkdir(parents=True, exist_ok=True)
        # Staged in a folder of this build's own, then put in place: two builds into one
        # out_dir at once (two commands, two test sessions) never compile in each other's
        # folder. The archive does not depend on the folder's name (tested).
        folder = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=final.parent))
        try:
            write_bytes_atomic(paths[key], pack(stage(name, version, folder, found,
                                                      stale[key], daqp)))
            shutil.rmtree(final, ignore_errors=True)
            try:
                os.replace(folder, final)
            except OSError:  # another build put its (equal) folder there first
                pass
        finally:
            shutil.rmtree(folder, ignore_errors=True)

    # The compilers are processes: one FMU per core builds them all in a fraction of the time,
    # and each archive is the same bytes whatever the order (tested).
    with ThreadPoolExecutor(max(1, min(len(stale), os.cpu_count() or 1))) as pool:
        for key, _ in zip(stale, pool.map(build_one, stale)):
            if log:
                log(f"built {paths[key]} ({stale[key]}, FMI {key[1]}, native: "
                    f"{', '.join(t.platform for t in found)})")
    return paths


__all__ = ["BUILD_INFO", "COMPILED", "DAQP_CACHE", "DAQP_ENVIRONMENT", "DAQP_FMU", "DEFAULT_OUT",
           "NATIVE_FMUS", "PLATFORM_FOLDERS", "Target", "build_native", "built_hash",
           "compile_command", "compiled_files", "content_hash", "daqp_sources", "fmu_paths",
           "pack", "stage", "targets"]
