"""``documentation/index.html`` of the native FMUs: the same page as the pythonfmu FMUs'
(``fmus/docs.py``: the model description's facts, the model's equations and ranges, how to
step it, the interface), with the native FMUs' host requirements.
"""

from __future__ import annotations

from pathlib import Path

from ..docs import fmu_documentation as _page

#: What a host must provide for a native FMU; Markdown with **strong** and `code` only.
HOST_REQUIREMENTS = (
    "**Platform**: Linux x86-64 (`binaries/linux64/`, FMI 3.0 `binaries/x86_64-linux/`) and "
    "Windows x86-64 (`binaries/win64/`, FMI 3.0 `binaries/x86_64-windows/`, when built with "
    "mingw-w64); any other platform compiles `sources/` (C99 and the C math library: FMI 2.0 "
    "`<SourceFiles>` in the model description, FMI 3.0 `sources/buildDescription.xml`).",
    "**Nothing else**: no Python, no interpreter, no library beyond the C runtime (libc and "
    "libm on Linux; Windows' own `KERNEL32.dll` and `msvcrt.dll`). The FMUs read no "
    "environment variable; the E-SSPC reads its way-point file (`waypoints_file`, absolute or "
    "relative to the working directory) when `trajectory = waypoints`. The E-SSPC carries "
    "DAQP (MIT, `sources/LICENSE-daqp.txt`) for its constrained mode.",
    "**Communication step**: each FMU's `DefaultExperiment` step (1 ms) is the step for a "
    "single-rate master; the controllers sample internally at their `sample_time` (any step "
    "that divides it works, others are refused with an error).",
    "**Errors**: a call the FMI state machine does not allow in the instance's state, a bad "
    "argument or value, or a bad or foreign FMU state returns Error with a logged message and "
    "changes nothing; a failure of the model returns Error and refuses later steps until a "
    "reset or the restore of an earlier FMU state.",
    "**Instances**: any number per process, in any order of the FMUs; no global state.",
)


def fmu_documentation(folder: Path) -> str:
    """The page of the native FMU staged in ``folder`` (its ``modelDescription.xml`` is
    final).

    Parameters
    ----------
    folder : path
        The FMU's folder before it is zipped (``fmus/native/build.py``).

    Returns
    -------
    str
        HTML.
    """
    return _page(folder, None, HOST_REQUIREMENTS)


__all__ = ["HOST_REQUIREMENTS", "fmu_documentation"]
