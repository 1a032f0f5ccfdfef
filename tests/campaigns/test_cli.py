"""``quadcosim sweep``: bad input is one line and exit 2; a small campaign end to end, and
its worst sample re-run as a single scenario from the emitted command line."""

from __future__ import annotations

import json
import shlex

import pytest

from quadcosim.campaigns.files import read_samples
from quadcosim.cli import main


@pytest.mark.parametrize("args, message", [
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "0"],
     "samples: expected an integer > 0"),
    (["--param", "plant.Iyy=gamma(k=2)", "--samples", "2"], "expected one of uniform, normal"),
    (["--param", "plant.Ixy=uniform(relative=0.2)", "--samples", "2"],
     "'plant.Ixy' is not a Real parameter"),
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "2", "--metric", "rmse"],
     "unknown metric 'rmse'"),
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "2", "--set", "stop_time=0.8",
      "--metric", "position.rmse_3d_m"],
     "--metric: position.rmse_3d_m is not measured by the runs of "),
    # the option checks are quadcosim.sweep's own (the command calls it)
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "2", "--retry-failed"],
     "retry_failed: only with resume"),
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "2", "--workers", "2",
      "--scheduler", "tcp://127.0.0.1:1"], "workers, scheduler and client exclude each other"),
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "2", "--tls-ca-file",
      "ca.pem"], "tls: only with a tls:// scheduler"),
    (["--param", "plant.Ixx=uniform(relative=0.2)", "--samples", "2", "--connect-timeout",
      "0"], "connect_timeout: expected a number of seconds in (0, 3600], got 0.0"),
])
def test_bad_input_exits_2_with_one_line(short_scenario, capsys, args, message):
    assert main(["sweep", "--scenario", str(short_scenario), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadcosim sweep: error: ") and message in err
    assert err.count("\n") == 1


def test_sweep_end_to_end_and_rerun_of_the_worst_sample(tmp_path, short_scenario, capsys):
    out = tmp_path / "sweep"
    code = main(["sweep", "--scenario", str(short_scenario), "--samples", "3", "--seed", "9",
                 "--param", "plant.Izz=uniform(relative=0.2)",
                 "--param", "events[0].value=uniform(low=0.25,high=0.75)",
                 "--sampling", "monte-carlo", "--workers", "1", "--out", str(out),
                 "--no-plots", "--no-progress"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "3 ok, 0 failed of 3 (monte-carlo, seed 9)" in printed
    summary = json.loads((out / "campaign.json").read_text())
    stats = summary["metrics"]["attitude.peak_error_deg"]
    assert stats["p5"] <= stats["p50"] <= stats["p95"] <= stats["max"]
    worst = summary["worst"]["disturbance.psi.peak_deg"][0]
    _, rows = read_samples(out / "samples.csv")
    assert worst["value"] == max(r["disturbance.psi.peak_deg"] for r in rows)

    argv = shlex.split(worst["command"])
    assert argv[:2] == ["quadcosim", "run"]
    argv[argv.index("--out") + 1] = str(tmp_path / "rerun")
    assert main([*argv[1:], "--no-plots", "--no-progress"]) == 0
    single = json.loads((tmp_path / "rerun" / "summary.json").read_text())
    psi = next(r for r in single["metrics"]["disturbance_responses"] if r["axis"] == "psi")
    assert psi["peak_deg"] == worst["value"]  # exactly the campaign's number


def test_a_short_campaign_reports_what_its_runs_do_not_cover(tmp_path, short_scenario, capsys):
    """The default metrics of a 0.8 s run of the short scenario: the position window [0.5, 2]
    s and the step at 1 s lie outside the runs, so those metrics are unavailable with the
    reason (campaign.json null, samples.csv empty, printed); the others are measured."""
    out = tmp_path / "sweep"
    assert main(["sweep", "--scenario", str(short_scenario), "--samples", "2", "--set",
                 "stop_time=0.8", "--param", "plant.Ixx=uniform(relative=0.2)", "--workers",
                 "1", "--out", str(out), "--no-plots", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    text = (out / "campaign.json").read_text()
    assert "NaN" not in text
    metrics = json.loads(text)["metrics"]
    window = "the run ends at 0.8 s, inside the window [0.5, 2] s"
    step = "the run ends at 0.8 s, before the response to the dist_tau_phi step at 1 s"
    for name, reason in [("position.rmse_3d_m", window), ("position.max_3d_m", window),
                         ("disturbance.phi.peak_deg", step),
                         ("disturbance.phi.settling_time_2pct_s", step)]:
        assert metrics[name] == {"n": 0, "non_finite": 0, "unavailable": 2, "p5": None,
                                 "p50": None, "p95": None, "min": None, "max": None,
                                 "mean": None, "unavailable_reason": reason}
        assert f"{name:44s} unavailable: {reason}" in printed.splitlines()
    measured = metrics["disturbance.psi.peak_deg"]
    assert measured["n"] == 2 and measured["unavailable"] == 0
    assert "unavailable_reason" not in measured
    columns, rows = read_samples(out / "samples.csv")
    lines = (out / "samples.csv").read_text().splitlines()
    at = columns.index("position.rmse_3d_m")
    assert all(line.split(",")[at] == "" for line in lines[1:])  # an empty cell, not nan
    assert all(r["status"] == "ok" and r["position.rmse_3d_m"] is None for r in rows)
    assert all(r["disturbance.psi.peak_deg"] > 0 for r in rows)
