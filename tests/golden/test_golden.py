"""The FMUs and the paper's run against the committed reference results (tests/golden/*.csv).

Each reference is compared to a relative tolerance of 1e-9 of each signal's range (the runs
are fixed-step and deterministic; the tolerance only allows another CPU's or libm's last
digits) and, for the FMUs alone, also as FMPy compares its suites' results
(``fmpy.util.validate_result``: no sample outside the tolerance tube around the reference).
The tube assumes signals that the samples resolve; the paper run's reference keeps every
100th row, where the first transient of the angle rates is a one-sample spike that FMPy's tube
flags even in the reference against itself, so it is compared by the tolerance alone. Columns
added to an FMU later are not in the reference and are not compared; a column the reference
has must still exist.

Every case runs for each flavour of the FMUs against the same reference: the pythonfmu FMU,
the native FMU as FMI 2.0 and as FMI 3.0 (docs/fmus.md).
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.util import validate_result

from ..conftest import SCENARIOS
from .cases import FMU_CASES, HERE, fmu_result, paper_result, read_reference

RELATIVE = 1e-9


def _compare(result: np.ndarray, reference: np.ndarray, tube: bool = True) -> None:
    if tube:
        assert validate_result(result, reference) == 0
    np.testing.assert_allclose(result["time"], reference["time"], rtol=0, atol=1e-12)
    for name in reference.dtype.names[1:]:
        assert name in result.dtype.names, f"{name} is in the reference but not in the result"
        span = float(np.ptp(reference[name])) or max(1.0, float(np.abs(reference[name]).max()))
        worst = float(np.max(np.abs(result[name] - reference[name])))
        assert worst <= RELATIVE * span, f"{name}: {worst:.3g} off (range {span:.3g})"


FLAVOURS = ("pythonfmu", "native", "native-fmi3")
#: A flavour → the FMI version of its native FMUs (None: the pythonfmu FMUs).
NATIVE_VERSION = {"pythonfmu": None, "native": "2.0", "native-fmi3": "3.0"}


@pytest.mark.parametrize("flavour", FLAVOURS)
@pytest.mark.parametrize("name", sorted(FMU_CASES))
def test_fmu_alone_in_fmpy_matches_its_reference(name, flavour, project_fmus, native_fmus):
    version = NATIVE_VERSION[flavour]
    path = project_fmus[name] if version is None else native_fmus[name, version]
    _compare(fmu_result(name, path), read_reference(HERE / f"{name}.csv"))


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_paper_run_matches_its_reference(flavour, tmp_path):
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    run(load(SCENARIOS / "paper.toml", fmus=flavour), out=tmp_path, plots=False, html=False)
    _compare(paper_result(tmp_path / "results.csv"), read_reference(HERE / "paper.csv"),
             tube=False)
