"""Helpers of the native FMUs' host tests (tests/fmus/test_native_hosts.py): the C host
(fmus/host/minimal_host.c) compiled for FMI 2.0 or 3.0, Linux or Windows; a root folder holding
only that host, the extracted FMUs and the C runtime, for a chroot; Wine; and libcosim's answer
to an FMU of each FMI version.

``python native_hosts.py libcosim FMU...`` loads each FMU as a libcosim slave (libcosimpy's
C library, without its Python wrapper, which crashes on the NULL that libcosim returns for an
FMU it cannot load) and prints, one line each, ``ok`` or libcosim's error message.

``python native_hosts.py fmutool FMU...`` runs ``fmutool -input FMU -check`` for each FMU in
this one process (``fmutool_checks``) and prints, as JSON, each FMU's exit status and output.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HOST_SOURCE = ROOT / "fmus" / "host" / "minimal_host.c"
WINDOWS_COMPILER = "x86_64-w64-mingw32-gcc"
#: where Debian's wine64 package puts its loader (bookworm: no wine64 on PATH without the
#: ``wine`` package's alternatives)
WINE_CANDIDATES = ("wine64", "/usr/lib/wine/wine64", "wine")


def fmi_headers() -> Path:
    """The FMI standard's headers, as the project vendors them (fmus/include/)."""
    return ROOT / "fmus" / "include"


def host_command(out: Path, fmi_version: str, windows: bool = False) -> list[str]:
    """The command that compiles minimal_host.c for FMI ``fmi_version`` ("2.0" or "3.0") into
    ``out``, for Linux with the system's cc or for Windows with mingw-w64 (-Wall -Werror, as
    tests/fmus/conftest.py); fails saying what to install when the compiler is missing."""
    compiler = WINDOWS_COMPILER if windows else (shutil.which("cc") or "gcc")
    assert shutil.which(compiler), (
        f"the host tests need {compiler}" + (" (Debian's gcc-mingw-w64-x86-64, which make test "
                                             "installs)" if windows else ""))
    command = [compiler, "-O2", "-Wall", "-Werror", f"-DFMI_VERSION={fmi_version[0]}",
               f"-I{fmi_headers()}", "-o", str(out), str(HOST_SOURCE)]
    return command + ([] if windows else ["-ldl", "-lm"])


def c_runtime(binaries) -> list[Path]:
    """The shared libraries ``ldd`` lists for ``binaries`` (the loader included)."""
    found = set()
    for binary in binaries:
        listing = subprocess.run(["ldd", str(binary)], capture_output=True, text=True,
                                 check=True).stdout
        found.update(re.findall(r"(/\S+)\s+\(0x", listing))
    return sorted(Path(p) for p in found)


def chroot_root(root: Path, host: Path, fmus: dict[str, Path], binaries) -> Path:
    """``root`` made to hold only ``/minimal_host``, the extracted FMUs as ``/fmus/<name>``
    and the libraries ``ldd`` lists for the host and the FMUs' ``binaries``, at their paths."""
    root.mkdir(parents=True)
    shutil.copy2(host, root / "minimal_host")
    for name, folder in fmus.items():
        shutil.copytree(folder, root / "fmus" / name)
    for library in c_runtime([host, *binaries]):
        target = root / library.relative_to("/")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(library.resolve(), target)
    return root


def wine() -> str:
    """The wine64 loader, or fails saying what to install."""
    for candidate in WINE_CANDIDATES:
        found = shutil.which(candidate)
        if found:
            return found
    raise AssertionError("the Windows test needs Debian's wine64 (make test installs it: its "
                         "native-hosts target)")


def wineserver() -> str:
    """The server beside the loader (``wineserver -k`` ends a prefix's server)."""
    loader = Path(wine()).resolve()
    for candidate in (loader.parent / "wineserver", loader.parent / "wineserver64"):
        if candidate.is_file():
            return str(candidate)
    found = shutil.which("wineserver")
    assert found, f"no wineserver beside {loader}"
    return found


def wine_environment(prefix: Path) -> dict[str, str]:
    """A Wine prefix of its own, quiet, without the Mono and Gecko installers."""
    return {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": str(prefix.parent),
            "WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml=",
            "LANG": "C.UTF-8"}


def windows_path(path: Path) -> str:
    """A Linux path as Wine's Z: drive shows it."""
    return "Z:" + str(Path(path).resolve())


def libcosim_answers(fmus: list[str]) -> list[str]:
    import ctypes

    from libcosimpy._internal import libcosimc
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    lib = libcosimc()
    lib.cosim_local_slave_create.restype = ctypes.c_void_p
    lib.cosim_local_slave_create.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    lib.cosim_local_slave_destroy.argtypes = [ctypes.c_void_p]
    lib.cosim_last_error_message.restype = ctypes.c_char_p
    answers = []
    for fmu in fmus:
        slave = lib.cosim_local_slave_create(os.fsencode(fmu), b"instance")
        if slave:
            lib.cosim_local_slave_destroy(slave)
            answers.append("ok")
        else:
            answers.append(lib.cosim_last_error_message().decode())
    return answers


def fmutool_checks(fmus: list[str]) -> dict[str, dict]:
    """``fmutool -input FMU -check`` for each FMU, one after the other in this process: the
    function that fmu-manipulation-toolbox's ``fmutool`` console script calls
    (``sys.exit(fmutool())``), given those arguments, with what it writes (its log goes to
    stdout) captured; the toolbox is imported once (0.4 s of the 0.6 s a check takes as a
    command). Returns FMU → ``{"exit": status, "text": output}``."""
    import io
    import logging
    import traceback

    from fmu_manipulation_toolbox.cli.fmutool import fmutool

    results = {}
    for fmu in fmus:
        output = io.StringIO()
        saved = sys.argv, sys.stdout, sys.stderr
        sys.argv, sys.stdout, sys.stderr = ["fmutool", "-input", fmu, "-check"], output, output
        logging.getLogger("fmu_manipulation_toolbox").handlers.clear()  # a fresh log each
        try:
            fmutool()
            status = 0
        except SystemExit as exc:  # as the console script exits
            status = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
            if isinstance(exc.code, str):
                print(exc.code, file=output)
        except Exception:  # as Python ends on one: the traceback, status 1
            traceback.print_exc(file=output)
            status = 1
        finally:
            sys.argv, sys.stdout, sys.stderr = saved
        results[fmu] = {"exit": status, "text": output.getvalue()}
    return results


if __name__ == "__main__":
    if sys.argv[1:2] == ["libcosim"]:
        print("\n".join(libcosim_answers(sys.argv[2:])))
    elif sys.argv[1:2] == ["fmutool"]:
        import json

        print(json.dumps(fmutool_checks(sys.argv[2:])))
    else:
        raise SystemExit(f"usage: {sys.argv[0]} libcosim|fmutool FMU...")
