"""Campaign files and options: validation, sampling, metric names, overrides."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from quadcosim.campaigns.spec import (
    flatten_metrics,
    load_campaign,
    metric_catalogue,
    parse_distribution_option,
    sample_key,
    sample_overrides,
)
from quadcosim.errors import UserError
from quadcosim.orchestrator.parse import toml_literal

INERTIA = {"plant.Ixx": {"distribution": "uniform", "relative": 0.2}}


def write_campaign(tmp_path, text: str):
    path = tmp_path / "campaign.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_campaign_file_resolves_distributions(tmp_path, short_scenario):
    path = write_campaign(tmp_path, f"""
scenario = "{short_scenario}"
samples = 8
seed = 3
[parameters."plant.Ixx"]
distribution = "uniform"
relative = 0.2
[parameters."plant.m"]
distribution = "normal"
relative_std = 0.05
[parameters."events[1].time"]
distribution = "uniform"
delta = 0.1
""")
    campaign = load_campaign(path)
    ixx, m, t = campaign.parameters
    assert (ixx.low, ixx.high, ixx.nominal) == pytest.approx((0.0032, 0.0048, 0.004))
    assert (m.mean, m.std) == pytest.approx((0.74, 0.037))
    assert (t.low, t.high) == pytest.approx((0.9, 1.1))
    assert campaign.name == "campaign" and campaign.sampling == "lhs"
    samples = campaign.draw()
    assert [s.index for s in samples] == list(range(8))
    # the same seed gives the same samples bit for bit; another seed others
    assert [s.values for s in campaign.draw()] == [s.values for s in samples]
    other = load_campaign(path, seed=4).draw()
    assert other[0].values != samples[0].values and other[0].key != samples[0].key


def test_latin_hypercube_has_one_sample_per_stratum(short_scenario):
    campaign = load_campaign(scenario=short_scenario, parameters=INERTIA, samples=10)
    values = np.array([s.values["plant.Ixx"] for s in campaign.draw()])
    strata = np.floor((values - 0.0032) / 0.0016 * 10).astype(int)
    assert sorted(strata) == list(range(10))


@pytest.mark.parametrize("parameters, samples, message", [
    ({"plant.Inertia": {"distribution": "uniform", "relative": 0.2}}, 4,
     "'plant.Inertia' is not a Real parameter or unconnected input of plant"),
    ({"rotor.Ixx": {"distribution": "uniform", "relative": 0.2}}, 4, "unknown parameter"),
    ({"plant.U1": {"distribution": "uniform", "relative": 0.2}}, 4,
     "'plant.U1' is not a Real parameter"),  # a connected input
    ({"plant.Ixx": {"distribution": "triangular", "low": 1}}, 4, "expected one of uniform, normal"),
    ({"plant.Ixx": {"distribution": "uniform", "low": 2.0, "high": 1.0}}, 4, "low < high"),
    ({"plant.Ixx": {"distribution": "uniform", "relative": 0.2, "low": 0}}, 4, "either low"),
    ({"plant.Ixx": {"distribution": "normal", "std": -1.0}}, 4, "expected a number > 0"),
    ({"plant.Ixx": {"distribution": "normal", "sigma": 1.0}}, 4, "unknown key 'sigma'"),
    ({"events[7].value": {"distribution": "uniform", "delta": 0.1}}, 4, "has 2 events"),
    ({"events[0].colour": {"distribution": "uniform", "delta": 0.1}}, 4, "unknown event field"),
    (INERTIA, 0, "samples: expected an integer from 1 to 1000000"),
    (INERTIA, 10**12, "samples: expected an integer from 1 to 1000000, got 1000000000000"),
    (INERTIA, -3, "samples: expected an integer from 1 to 1000000"),
])
def test_bad_input_is_one_line_user_error(short_scenario, parameters, samples, message):
    with pytest.raises(UserError, match=message.replace("(", r"\(").replace("[", r"\[")) as err:
        load_campaign(scenario=short_scenario, parameters=parameters, samples=samples)
    assert "\n" not in str(err.value)


def test_campaign_file_errors_name_the_file_and_field(tmp_path, short_scenario):
    path = write_campaign(tmp_path, f'scenario = "{short_scenario}"\nsamples = 2\n'
                                    f'metrics = ["position.rmse_4d_m"]\n'
                                    f'[parameters."plant.Ixx"]\ndistribution = "uniform"\n'
                                    f'relative = 0.2\n')
    with pytest.raises(UserError, match=rf"^{path}: metrics\[0\]: unknown metric"):
        load_campaign(path)
    path.write_text(f'scenario = "{short_scenario}"\nsample = 2\n')
    with pytest.raises(UserError, match=rf"^{path}: sample: unknown field"):
        load_campaign(path)
    path.write_text('scenario = "missing.toml"\nsamples = 2\n')
    with pytest.raises(UserError, match=rf"^{path}: scenario: file not found"):
        load_campaign(path)


def test_param_option_syntax():
    assert parse_distribution_option("plant.Ixx=uniform(relative=0.2)") == \
        ("plant.Ixx", {"distribution": "uniform", "relative": 0.2})
    assert parse_distribution_option("events[1].time = normal(mean=15, std=0.5)") == \
        ("events[1].time", {"distribution": "normal", "mean": 15.0, "std": 0.5})
    for bad in ("plant.Ixx", "plant.Ixx=uniform", "plant.Ixx=uniform(low=a)"):
        with pytest.raises(UserError, match="--param"):
            parse_distribution_option(bad)


def test_overrides_are_exact_and_rewrite_events():
    events = [{"time": 5.0, "variable": "plant.dist_tau_psi", "action": "set", "value": 0.5}]
    value = 0.1 + 0.2  # not a short decimal
    overrides = sample_overrides({"plant.Ixx": value, "events[0].value": 0.75}, events)
    assert overrides[0] == f"plant.Ixx={value!r}"
    assert tomllib.loads(f"v = {overrides[0].split('=', 1)[1]}")["v"] == value
    name, text = overrides[1].split("=", 1)
    assert name == "events"
    assert tomllib.loads(f"v = {text}")["v"] == [{**events[0], "value": 0.75}]
    assert events[0]["value"] == 0.5  # the base is not modified


def test_toml_literals_round_trip():
    data = {"name": "a\"b", "x": [1, 2.5, True], "t": {"u": {"v": -1e-300}},
            "events": [{"time": 1.0}, {"time": math.inf}]}
    assert tomllib.loads("".join(f"{k} = {toml_literal(v)}\n" for k, v in data.items())) == data


def test_sample_key_depends_on_index_values_and_seed():
    key = sample_key(0, {"a": 1.0}, 1)
    assert key != sample_key(1, {"a": 1.0}, 1) != sample_key(0, {"a": 1.0}, 2)
    assert key != sample_key(0, {"a": 1.0 + 1e-16 * 2}, 1)
    assert key == sample_key(0, {"a": 1.0}, 1)


def test_metric_catalogue_matches_a_real_run(short_scenario):
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    scenario = load(short_scenario)
    result = run(scenario, write=False)
    flat = flatten_metrics(result.summary["metrics"])
    assert sorted(flat) == sorted(metric_catalogue(scenario))
    assert flat["attitude.peak_error_deg"] == max(flat["disturbance.psi.peak_deg"],
                                                  flat["disturbance.phi.peak_deg"])


def test_metrics_after_the_stop_time_are_reported_unavailable(short_scenario):
    """A 0.8 s run of the short scenario (window [0.5, 2] s, steps at 0.5 and 1 s) cannot
    measure the position metrics nor the response to the step at 1 s: the default set keeps
    them, with the reason, and the rest is measured."""
    campaign = load_campaign(scenario=short_scenario, parameters=INERTIA, samples=2,
                             overrides=["stop_time=0.8"])
    assert "disturbance.psi.peak_deg" in campaign.metrics
    assert "disturbance.phi.peak_deg" in campaign.metrics
    assert campaign.unavailable == {
        "position.rmse_3d_m": "the run ends at 0.8 s, inside the window [0.5, 2] s",
        "position.max_3d_m": "the run ends at 0.8 s, inside the window [0.5, 2] s",
        "disturbance.phi.peak_deg":
            "the run ends at 0.8 s, before the response to the dist_tau_phi step at 1 s",
        "disturbance.phi.settling_time_2pct_s":
            "the run ends at 0.8 s, before the response to the dist_tau_phi step at 1 s"}


def test_every_metric_a_run_cannot_measure(short_scenario):
    from quadcosim.campaigns.spec import UncertainParameter, unavailable_metrics
    from quadcosim.paper.project import load

    full = load(short_scenario)
    assert unavailable_metrics(full) == {
        "attitude.max_abs_error_after_2s_rad":
            "the run ends at 2 s, with nothing after its first 2 s (left out)"}
    short = load(short_scenario, ["stop_time=0.4"])
    gaps = unavailable_metrics(short)
    assert set(gaps) == {*(m for m in metric_catalogue(short) if m.startswith("position.")),
                         "attitude.max_abs_error_after_2s_rad", "attitude.peak_error_rad",
                         "attitude.peak_error_deg",
                         *(f"attitude.steady_state_error_{a}_rad" for a in ("phi", "theta", "psi")),
                         *(f"disturbance.{label}.{k}" for label in ("psi", "phi") for k in (
                             "peak_rad", "peak_deg", "time_of_peak_s", "time_within_tolerance_s",
                             "settling_time_2pct_s", "steady_state_error_rad"))}
    assert gaps["attitude.peak_error_deg"] == \
        "no moment disturbance step (a set event on plant.dist_tau_*) is inside the run " \
        "[0, 0.4] s"
    # a sampled step time that can fall inside the run is measured by some samples
    events = [{"time": 0.5, "variable": "plant.dist_tau_psi", "action": "set", "value": 0.5},
              {"time": 1.0, "variable": "plant.dist_tau_phi", "action": "set", "value": 1.0}]
    sometimes = UncertainParameter("events[0].time", "uniform", 0.5, low=0.2, high=0.8)
    never = UncertainParameter("events[1].time", "uniform", 1.0, low=0.6, high=1.2)
    gaps = unavailable_metrics(short, events, [sometimes, never])
    assert "disturbance.psi.peak_deg" not in gaps and "attitude.peak_error_deg" not in gaps
    assert gaps["disturbance.phi.peak_deg"] == (
        "the run [0, 0.4] s never holds the response to the dist_tau_phi step, whose time is "
        "sampled in [0.6, 1.2] s")


def test_a_requested_metric_the_runs_cannot_measure_is_refused(tmp_path, short_scenario):
    path = write_campaign(tmp_path, f"""
scenario = "{short_scenario}"
overrides = ["stop_time=0.8"]
samples = 2
metrics = ["effort.integral_U1_squared_N2s", "disturbance.phi.peak_deg"]
[parameters."plant.Ixx"]
distribution = "uniform"
relative = 0.2
""")
    with pytest.raises(UserError) as error:
        load_campaign(path)
    assert str(error.value) == (
        f"{path}: metrics[1]: disturbance.phi.peak_deg is not measured by the runs of "
        f"{short_scenario}: the run ends at 0.8 s, before the response to the dist_tau_phi "
        f"step at 1 s")
    # measured with the stop time the scenario has
    assert load_campaign(path, overrides=["stop_time=2"]).unavailable == {}


def test_base_scenario_must_be_toml(tmp_path):
    archive = tmp_path / "paper.ssp"
    archive.write_bytes(b"PK")
    with pytest.raises(UserError, match="must be a TOML scenario file"):
        load_campaign(scenario=archive, parameters=INERTIA, samples=2)
