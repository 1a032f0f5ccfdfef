"""Build fmusim, the Modelica Association's command-line FMU simulator, from the sources
vendored in third_party/fmusim/ (Reference-FMUs v0.0.39, its README) against Debian's
libraries, for the native FMUs' host tests (tests/fmus/test_native_hosts.py).

    .venv/bin/python tests/fmus/fmusim_build.py [OUT_DIR]    # prints the binary's path

One ``gcc`` line over the ``.c`` files that ``third_party/fmusim/fmusim/CMakeLists.txt``
lists in its ``sources``, with Debian's ``libminizip`` in place of the bundled
``contrib/minizip`` files and SUNDIALS 6 (``-DSUN_COMM_NULL=NULL``). The binary goes to
``OUT_DIR/<hash>/fmusim`` (default ``build/fmusim/``), the hash of the command, the sources and
the compiler's version: a second build with the same inputs is a no-op.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ROOT / "third_party" / "fmusim"
DEFAULT_OUT = ROOT / "build" / "fmusim"
VERSION = "0.0.39"
#: Debian's headers the build needs, and the package of each (make test's native-hosts target)
HEADERS = {"cvode/cvode.h": "libsundials-dev", "libxml2/libxml/parser.h": "libxml2-dev",
           "zlib.h": "zlib1g-dev", "minizip/unzip.h": "libminizip-dev"}
LIBRARIES = ("-lxml2", "-lz", "-lminizip", "-lsundials_cvode", "-lsundials_nvecserial", "-ldl",
             "-lm")
#: the bundled minizip of the CMakeLists, replaced by Debian's libminizip
_BUNDLED = "${ZLIB_SRC_DIR}/contrib/minizip/"


def listed_sources() -> list[str]:
    """The ``.c`` files of the CMakeLists' ``set(sources ...)``, relative to ``fmusim/``,
    without the bundled minizip (Debian's libminizip is linked instead)."""
    text = (SOURCES / "fmusim" / "CMakeLists.txt").read_text()
    block = re.search(r"set\(sources\s(.*?)\)", text, re.S)
    assert block, "no set(sources ...) in third_party/fmusim/fmusim/CMakeLists.txt"
    return [item for item in block.group(1).split()
            if item.endswith(".c") and not item.startswith(_BUNDLED)]


def command(output: str) -> list[str]:
    """The gcc command, run in ``third_party/fmusim/fmusim/``."""
    return ["gcc", "-O2", "-w", "-DSUN_COMM_NULL=NULL", f'-DFMUSIM_VERSION="{VERSION}"',
            "-I.", "-I../include", "-I/usr/include/libxml2", "-I/usr/include/minizip",
            "-o", output, *listed_sources(), *LIBRARIES]


def _digest() -> str:
    digest = hashlib.sha256(" ".join(command("fmusim")).encode())
    for path in sorted(SOURCES.rglob("*")):
        if path.is_file():
            digest.update(path.relative_to(SOURCES).as_posix().encode())
            digest.update(path.read_bytes())
    version = subprocess.run(["gcc", "--version"], capture_output=True, text=True, check=True)
    digest.update(version.stdout.encode())
    return digest.hexdigest()[:16]


def build(out_dir: Path = DEFAULT_OUT) -> Path:
    """fmusim built into ``out_dir`` (module docstring); raises with what is missing."""
    assert shutil.which("gcc"), "building fmusim needs gcc"
    missing = sorted({package for header, package in HEADERS.items()
                      if not (Path("/usr/include") / header).is_file()})
    assert not missing, ("building fmusim needs Debian's " + ", ".join(missing)
                         + " (make test installs them: its native-hosts target)")
    binary = Path(out_dir) / _digest() / "fmusim"
    if binary.is_file():
        return binary
    binary.parent.mkdir(parents=True, exist_ok=True)
    partial = binary.with_name(f"fmusim.{os.getpid()}.partial")
    done = subprocess.run(command(str(partial)), cwd=SOURCES / "fmusim", capture_output=True,
                          text=True)
    assert done.returncode == 0, f"building fmusim failed:\n{done.stderr[-3000:]}"
    partial.replace(binary)
    return binary


if __name__ == "__main__":
    print(build(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT))
