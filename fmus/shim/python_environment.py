"""Describe the running Python for the FMU binary, which brings Python up in a host without one.

Run as a script (``python quadcosim_python_environment.py``), it prints one ``key=value``
line per fact, ``path=`` once per ``sys.path`` entry in order:

``version``
    ``major.minor`` of this Python (the FMU binary was compiled for one version);
``library``
    its shared ``libpython`` (empty when it has none: a Python built without
    ``--enable-shared`` cannot be loaded into another program);
``executable``, ``base_executable``, ``prefix``, ``exec_prefix``, ``base_prefix``,
``base_exec_prefix``
    ``sys.executable`` … ``sys.base_exec_prefix``, so that the embedded interpreter sees the
    same installation (a virtual environment stays one);
``path``
    the module search path without this script's own folder, so numpy and the other
    packages of this environment are found.

Who runs it: the FMU build (``fmus/build.py``) with the build's interpreter, writing the
output to ``resources/quadcosim_python.txt``; and the FMU binary
(``fmus/shim/python_runtime.c``) with the interpreter named by the environment variable
``QUADCOSIM_FMU_PYTHON``, which overrides that record. Standard library only: the Python
described need not have quadcosim installed.
"""

import os
import sys
import sysconfig


def shared_library():
    """The path of this Python's shared libpython, or '' when there is none."""
    names = [sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")]
    folders = [sysconfig.get_config_var("LIBDIR")]
    multiarch = sysconfig.get_config_var("MULTIARCH")
    if folders[0] and multiarch:
        folders.append(os.path.join(folders[0], multiarch))
    for folder in filter(None, folders):
        for name in filter(None, names):
            candidate = os.path.join(folder, name)
            if name.endswith(".so") or ".so." in name:
                if os.path.isfile(candidate):
                    return candidate
    return ""


def describe():
    """The ``key=value`` lines (see the module docstring)."""
    here = os.path.dirname(os.path.abspath(__file__))
    facts = [("version", f"{sys.version_info[0]}.{sys.version_info[1]}"),
             ("library", shared_library()),
             ("executable", sys.executable),
             ("base_executable", getattr(sys, "_base_executable", sys.executable)),
             ("prefix", sys.prefix), ("exec_prefix", sys.exec_prefix),
             ("base_prefix", sys.base_prefix), ("base_exec_prefix", sys.base_exec_prefix)]
    facts += [("path", os.path.abspath(entry)) for entry in sys.path
              if entry and os.path.abspath(entry) != here]
    for key, value in facts:
        if "\n" in value:
            raise SystemExit(f"{key} {value!r}: a line break cannot be recorded")
    return [f"{key}={value}" for key, value in facts]


if __name__ == "__main__":
    print("\n".join(describe()))
