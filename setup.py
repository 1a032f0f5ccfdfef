"""The wheel's one build step beyond pyproject.toml: the native FMUs, prebuilt.

``pip wheel .`` (and ``pip install`` of the sdist) runs setuptools' ``build_py``; the command
below then builds the 8 native FMUs (4 models × FMI 2.0 / 3.0) with the project's own native
build, :func:`quadcosim.fmus.native.build.build_native`, imported from this source tree and
called exactly as a checkout calls it (``quadcosim build --flavour native``): into
``build/fmus/native/`` of the tree (its content-hash cache: a checkout whose FMUs are up to
date is not compiled again), DAQP's C sources from its source distribution on the package
index (``build/daqp/``, or ``$QUADCOSIM_DAQP_SDIST``). The ``.fmu`` files are copied into the
wheel as ``quadcosim/fmus/native/prebuilt/fmi2|fmi3/<FMU>.fmu`` (:mod:`quadcosim.places`),
where the installed tool takes them instead of compiling (``quadcosim.paper.project``).

* No mingw-w64 (``x86_64-w64-mingw32-gcc``) on ``PATH``: the build still succeeds and the
  FMUs carry their Linux binary and ``sources/`` only, as the checkout's build would; a
  warning says so on stderr (``pip wheel -v`` shows it) and each FMU's build record
  (``resources/quadcosim_build.json``, ``platforms``) lists no Windows folder.
* No DAQP source distribution (offline, no ``$QUADCOSIM_DAQP_SDIST``): the build fails. The
  checkout's build then makes an E-SSPC FMU without the QP solver; a wheel would ship it to
  every user, so it refuses.
* An editable install (``pip install -e``, the Makefile's) builds no FMU: a checkout builds
  them on demand.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import shutil
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.errors import SetupError

ROOT = Path(__file__).resolve().parent


class _SourceTree(importlib.abc.MetaPathFinder):
    """Imports the quadcosim packages from this tree, with pyproject.toml's package-dir
    mapping (``quadcosim.fmus`` is ``fmus/`` …): the native build runs from its sources, in
    the build environment, before anything is installed."""

    def __init__(self, package_dir: dict[str, str]):
        self.package_dir = package_dir

    def find_spec(self, name, path=None, target=None):
        folder = self.package_dir.get(name)
        if folder is None:
            return None
        folder = ROOT / folder
        return importlib.util.spec_from_file_location(
            name, folder / "__init__.py", submodule_search_locations=[str(folder)])


def _warn(message: str) -> None:
    bar = "*" * 78
    print(f"\n{bar}\nWARNING (quadcosim wheel): {message}\n{bar}\n", file=sys.stderr,
          flush=True)


def build_native_fmus(package_dir: dict[str, str], build_lib: Path) -> list[Path]:
    """Build the native FMUs with this tree's native build and copy them into the package
    being built (``build_lib/quadcosim/<PREBUILT_NATIVE>/fmi2|fmi3/<FMU>.fmu``); the copied
    files."""
    finder = _SourceTree(package_dir)
    sys.meta_path.insert(0, finder)
    try:
        from quadcosim.fmus.native import build as native
        from quadcosim.places import PREBUILT_NATIVE

        def log(line: str) -> None:
            print(f"quadcosim native FMUs: {line}", file=sys.stderr, flush=True)
            if line.startswith(native.WINDOWS_COMPILER):
                _warn(f"{native.WINDOWS_COMPILER} (mingw-w64) is not on PATH: the wheel's "
                      "native FMUs get no Windows binary (binaries/win64, x86_64-windows), "
                      "only Linux's and their sources/; their build records' 'platforms' "
                      "say so. Install Debian's gcc-mingw-w64-x86-64 and rebuild the wheel "
                      "for FMUs with Windows binaries.")

        out = native.DEFAULT_OUT  # build/fmus/native/ of this tree, as in a checkout
        from quadcosim.errors import UserError

        try:
            sources = native.daqp_sources(log=log)
        except UserError as exc:
            raise SetupError(str(exc)) from None
        if sources is None:
            raise SetupError(
                "the native E-SSPC FMU compiles DAQP from its source distribution, which "
                "could not be had (see above): give its .tar.gz in "
                f"${native.DAQP_ENVIRONMENT}, or build where the package index is reachable")
        built = native.build_native(out, log=log)
        destination = Path(build_lib) / "quadcosim" / PREBUILT_NATIVE
        shutil.rmtree(destination, ignore_errors=True)
        copied = []
        for path in built.values():
            target = destination / Path(path).relative_to(out)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
            copied.append(target)
        return copied
    finally:
        sys.meta_path.remove(finder)
        for name in [n for n in sys.modules if n == "quadcosim" or n.startswith("quadcosim.")]:
            del sys.modules[name]


class BuildPyWithNativeFmus(build_py):
    """setuptools' build_py, then the native FMUs into the build's ``quadcosim`` package."""

    def run(self):
        super().run()
        self._native = []
        if getattr(self, "editable_mode", False):
            return
        self._native = [str(p) for p in build_native_fmus(
            dict(self.distribution.package_dir), Path(self.build_lib))]

    def get_outputs(self, include_bytecode=True):
        return super().get_outputs(include_bytecode) + list(getattr(self, "_native", []))


setup(cmdclass={"build_py": BuildPyWithNativeFmus})
