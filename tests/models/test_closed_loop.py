"""The paper's claims, in numbers, on the in-process closed loop (nominal and ±20 % inertia)."""

import numpy as np
import pytest

from quadcosim.models.closed_loop import ClosedLoopConfig, paper_variants, simulate
from quadcosim.models.metrics import tracking_metrics
from quadcosim.models.parameters import ESSPCParameters, ParameterError


@pytest.fixture(scope="module")
def paper_runs():
    runs = {}
    for label, config in paper_variants().items():
        result = simulate(config)
        runs[label] = (result, tracking_metrics(result.time, result.columns, config.trajectory,
                                                config.disturbances))
    return runs


@pytest.mark.parametrize("label", ["nominal", "inertia +20%", "inertia -20%"])
def test_paper_claims_perfect_tracking_and_rejection(paper_runs, label):
    result, m = paper_runs[label]
    assert m["position"]["rmse_3d_m"] <= 0.05
    assert m["position"]["max_3d_m"] <= 0.15
    assert [r["axis"] for r in m["disturbance_responses"]] == ["psi", "phi", "theta"]
    for r in m["disturbance_responses"]:
        assert r["peak_deg"] < 3.0
        assert r["time_within_tolerance_s"] < 2.0
        assert abs(r["steady_state_error_rad"]) < 1e-5


def test_disturbances_really_act(paper_runs):
    result, m = paper_runs["nominal"]
    peaks = [r["peak_rad"] for r in m["disturbance_responses"]]
    # a 1 N·m step on roll peaks near ω_u² d · max of the impulse response of 1/(s²+k_d s+k_i)
    t = np.linspace(0, 1, 100001)
    impulse = np.exp(-8.660254 * t) * np.sin(5 * t) / 5
    assert peaks[1] == pytest.approx(0.49 * 1.0 * impulse.max(), rel=0.05)
    i15 = np.searchsorted(result.time, 15.0)
    assert result["hinf.tau_phi"][i15 + 3000] == pytest.approx(-1.0, abs=0.01)


def test_inertia_variants_use_the_nominal_controller(paper_runs):
    for label, scale in (("inertia +20%", 1.2), ("inertia -20%", 0.8)):
        config = paper_variants()[label]
        assert config.plant.Ixx == pytest.approx(0.004 * scale)
        assert config.hinf.Ixx == 0.004
    a, b = paper_runs["nominal"][0], paper_runs["inertia +20%"][0]
    assert np.abs(a["hinf.tau_phi"] - b["hinf.tau_phi"]).max() > 1e-3


def test_sample_time_must_be_a_multiple_of_the_step():
    with pytest.raises(ParameterError, match="sample_time"):
        simulate(ClosedLoopConfig(esspc=ESSPCParameters(sample_time=0.0105), stop_time=1.0))
