"""The paper's scenario through the three project FMUs.

- Gauss–Seidel (mpc -> hinf -> plant) equals the in-process closed loop of the same scenario
  files bit for bit, read back from results.csv (written with exact float round-trip);
- Jacobi differs by one communication step of delay, measured;
- the tracking metrics from results.csv reproduce the in-process ones for nominal and ±20 %
  inertia, and the metrics the run computed while it went equal the batch computation on
  its table to the last bit.
(Speed is measured in bench/, not asserted here.)
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from quadcosim.cli import main as quadcosim
from quadcosim.fileio import json_ready
from quadcosim.models.closed_loop import simulate
from quadcosim.models.metrics import POSITION_KEYS, tracking_metrics
from quadcosim.orchestrator.tables import read_table
from quadcosim.paper.inprocess import closed_loop_config
from quadcosim.paper.metrics import disturbance_steps, reference_trajectory, roles
from quadcosim.paper.project import load
from quadcosim.paper.run import run

from ..conftest import simulate as simulate_file
from .conftest import REPO

SCENARIOS = {"nominal": "paper.toml", "inertia +20%": "paper-inertia-plus20.toml",
             "inertia -20%": "paper-inertia-minus20.toml"}


@pytest.fixture(scope="module")
def inprocess(project_fmus):
    """label → (config, in-process result) of the same scenario files (one definition)."""
    configs = {label: closed_loop_config(load(REPO / "scenarios" / name))
               for label, name in SCENARIOS.items()}
    return {label: (config, simulate(config)) for label, config in configs.items()}


@pytest.fixture(scope="module")
def cosim(project_fmus, tmp_path_factory):
    """label → (time, columns, summary) read back from each run's results folder."""
    runs = {}
    for label, name in SCENARIOS.items():
        out = tmp_path_factory.mktemp(name.removesuffix(".toml"))
        if label == "nominal":  # the CLI as a user runs it, plots included
            assert quadcosim(["run", str(REPO / "scenarios" / name), "--out", str(out),
                              "--no-progress"]) == 0
        else:
            run(load(REPO / "scenarios" / name), out=out, plots=False)
        time, columns = read_table(out / "results.csv")
        runs[label] = (time, columns, json.loads((out / "summary.json").read_text()), out)
    return runs


def test_gauss_seidel_equals_the_inprocess_loop(cosim, inprocess):
    for label in SCENARIOS:
        time, columns, summary, _ = cosim[label]
        reference = inprocess[label][1]
        assert summary["order"] == ["mpc", "hinf", "plant"]
        assert time.shape == reference.time.shape
        np.testing.assert_array_equal(time, reference.time)
        errors = {name: float(np.max(np.abs(columns[name] - values)))
                  for name, values in reference.columns.items()}
        worst = max(errors, key=errors.get)
        assert errors[worst] == 0.0, f"{label}: {worst} differs by {errors[worst]:.3g}"


def test_tracking_metrics_from_results_csv_reproduce_inprocess(cosim, inprocess):
    for label in SCENARIOS:
        time, columns, summary, _ = cosim[label]
        config, reference = inprocess[label]
        from_csv = tracking_metrics(time, columns, config.trajectory, config.disturbances)
        expected = tracking_metrics(reference.time, reference.columns, config.trajectory,
                                    config.disturbances)
        assert from_csv["position"]["rmse_3d_m"] == pytest.approx(
            expected["position"]["rmse_3d_m"], rel=1e-9)
        assert from_csv["position"]["max_3d_m"] == pytest.approx(
            expected["position"]["max_3d_m"], rel=1e-9)
        for got, want in zip(from_csv["disturbance_responses"],
                             expected["disturbance_responses"], strict=True):
            assert got["peak_rad"] == pytest.approx(want["peak_rad"], rel=1e-9)
            assert got["time_within_tolerance_s"] == pytest.approx(
                want["time_within_tolerance_s"], abs=1e-12)
        # summary.json's metrics, computed while the run went (the table never in memory),
        # are the batch computation on its table to the last bit (JSON turns NaN into null)
        assert summary["metrics"] == json.loads(json.dumps(from_csv).replace("NaN", "null"))
    # README's table: RMSE 0.0197 m, max 0.0512 m in all three cases
    for label in SCENARIOS:
        position = cosim[label][2]["metrics"]["position"]
        assert round(position["rmse_3d_m"], 4) == 0.0197
        assert round(position["max_3d_m"], 4) == 0.0512


SHORT_RUNS = {
    2.0: ("the run ends at 2 s, before the window [10, 40] s starts", [], ["psi", "phi", "theta"]),
    12.0: ("the run ends at 12 s, inside the window [10, 40] s", ["psi"], ["phi", "theta"]),
}


@pytest.mark.parametrize("stop", SHORT_RUNS)
def test_a_short_run_reports_what_it_does_not_cover_as_unavailable(project_fmus, tmp_path,
                                                                   capsys, stop):
    """A run that ends before the position window [10, 40] s, or inside it, has no position
    metrics (null, with the reason; never a number over a part of the window), nor a
    response to a step after its end; the online metrics stay the batch reference's."""
    position_reason, measured, unmeasured = SHORT_RUNS[stop]
    out = tmp_path / "short"
    assert quadcosim(["run", str(REPO / "scenarios" / "paper.toml"), "--set",
                      f"stop_time={stop:g}", "--out", str(out), "--no-plots",
                      "--no-progress"]) == 0
    printed = capsys.readouterr().out
    text = (out / "summary.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    metrics = json.loads(text)["metrics"]
    position = metrics["position"]
    assert position["window_s"] == [10.0, 40.0] and position["rmse_3d_m"] is None
    assert all(position[k] is None for k in POSITION_KEYS)
    assert position["unavailable"] == position_reason
    assert f"position over [10, 40] s unavailable: {position_reason}" in printed
    responses = {r["axis"]: r for r in metrics["disturbance_responses"]}
    assert list(responses) == ["psi", "phi", "theta"]  # every step, in time order
    for axis in measured:
        assert responses[axis]["peak_deg"] > 0 and "unavailable" not in responses[axis]
    for axis in unmeasured:
        r = responses[axis]
        assert r["peak_deg"] is None and r["settling_time_2pct_s"] is None
        assert r["unavailable"] == (f"the run ends at {stop:g} s, before the response to the "
                                    f"{r['channel']} step at {r['start_s']:g} s")
        assert f"{axis} response to the step at {r['start_s']:g} s unavailable" in printed
    assert (metrics["attitude"]["max_abs_error_after_2s_rad"] is None) == (stop <= 2.0)
    assert metrics["effort"]["integral_U1_squared_N2s"] > 0
    # the metrics computed while the run went are the batch reference on its table
    scenario = load(REPO / "scenarios" / "paper.toml", [f"stop_time={stop:g}"])
    r = roles(scenario)
    time, columns = read_table(out / "results.csv")
    batch = tracking_metrics(time, columns, reference_trajectory(scenario, r.mpc),
                             disturbance_steps(scenario, r.plant), r.window, r.tolerance)
    assert metrics == json.loads(json.dumps(json_ready(batch)))


def test_results_folder_has_table_summary_and_plots(cosim):
    _, columns, summary, out = cosim["nominal"]
    assert summary["status"] == "complete"
    for name in ("results.csv", "summary.json", "fig2_path_3d.png", "fig3_positions.png",
                 "fig4_attitudes.png", "fig5_inputs_disturbances.png"):
        assert (out / name).is_file(), name
    assert not (out / "results.csv.partial").exists()
    assert {"plant.x", "mpc.x_ref", "hinf.tau_phi", "plant.dist_tau_psi"} <= set(columns)


def test_jacobi_differs_by_one_step_of_delay(project_fmus, inprocess):
    """Under Jacobi every instance steps on the previous exchange: the H∞ torque reaches the
    plant one step (1 ms) late and the E-SSPC's references reach the H∞ loop 1 ms late. The
    paths differ by a little; the closed loop stays the same to a few per cent."""
    jacobi = simulate_file(REPO / "scenarios" / "paper.toml", algorithm="jacobi")
    config, reference = inprocess["nominal"]
    assert jacobi.summary["algorithm"] == "jacobi"
    position = np.stack([jacobi[f"plant.{a}"] - reference[f"plant.{a}"] for a in "xyz"])
    attitude = np.stack([jacobi[f"plant.{a}"] - reference[f"plant.{a}"]
                         for a in ("phi", "theta", "psi")])
    max_position, max_attitude = np.abs(position).max(), np.abs(attitude).max()
    assert 1e-6 < max_position < 0.05
    assert 1e-6 < max_attitude < 0.05
    # Row 0 is the same (both controllers compute from the initial state); the difference
    # starts after the first exchange, when the plant steps on the controllers' outputs from
    # before t = 0 (their initial values) instead of those computed at t = 0.
    assert jacobi["mpc.U1"][0] == reference["mpc.U1"][0]
    assert jacobi["plant.z"][1] != reference["plant.z"][1]
    metrics = tracking_metrics(jacobi.time, jacobi.columns, config.trajectory,
                               config.disturbances)
    expected = tracking_metrics(reference.time, reference.columns, config.trajectory,
                                config.disturbances)
    assert metrics["position"]["rmse_3d_m"] == pytest.approx(
        expected["position"]["rmse_3d_m"], rel=0.05)
    print(f"Jacobi - Gauss-Seidel: max |position| {max_position:.3g} m, "
          f"max |attitude| {max_attitude:.3g} rad")


def test_variants_are_the_paper_with_scaled_plant_inertia(project_fmus):
    plus = load(REPO / "scenarios" / "paper-inertia-plus20.toml")
    by_set = load(REPO / "scenarios" / "paper.toml",
                  ["plant.Ixx=0.0048", "plant.Iyy=0.0048", "plant.Izz=0.01008"])
    assert plus.instances["plant"].parameters == by_set.instances["plant"].parameters
    assert plus.instances["hinf"].parameters == {"sample_time": 0.001}  # nominal inertia
    assert [e.time for e in plus.events] == [5.0, 15.0, 25.0]


def test_fault_injection_lost_rotor_and_stuck_sensor(project_fmus, tmp_path):
    """A lost rotor (rotor mode, rotor_efficiency_1 = 0 at 1 s) and a stuck height sensor
    (the E-SSPC's z frozen at 1 s) change the run only from 1 s on."""
    short = ["stop_time=2.0", "plant.rotor_mode=true"]
    healthy = simulate_file(REPO / "scenarios" / "paper.toml", short)
    faults = tmp_path / "faults.toml"
    faults.write_text(f'extends = "{(REPO / "scenarios" / "paper.toml").as_posix()}"\n'
                      'name = "faults"\n'
                      "[[events]]\ntime = 1.0\nvariable = \"plant.rotor_efficiency_1\"\n"
                      "action = \"set\"\nvalue = 0.0\n"
                      "[[events]]\ntime = 1.0\nvariable = \"plant.z\"\naction = \"set\"\n"
                      "value = 0.9\n")
    rotor = simulate_file(faults, short)
    assert rotor["plant.rotor_efficiency_1"][999] == 1.0
    assert rotor["plant.rotor_efficiency_1"][1000] == 0.0
    assert rotor["plant.rotor_thrust_1"][1001] == 0.0  # the lost rotor gives no thrust
    assert rotor["plant.rotor_thrust_1"][999] > 0.0
    # Before the faults the run is the healthy one; after them it is not.
    before = slice(0, 1000)  # row 1000 (t = 1 s) already holds the E-SSPC output on z = 0.9
    for name in ("plant.x", "plant.z", "mpc.U1"):
        np.testing.assert_array_equal(rotor[name][before], healthy[name][before])
    assert np.abs(rotor["plant.z"][1500:] - healthy["plant.z"][1500:]).max() > 1e-3
    assert np.abs(rotor["mpc.U1"][1200:] - healthy["mpc.U1"][1200:]).max() > 1e-3


def test_the_paper_is_defined_once(project_fmus):
    """scenarios/paper.toml, read through the FMUs' own parameter mapping, is the models'
    default loop (ClosedLoopConfig(): the paper's values), and its ±20 % variants differ from
    it only in the plant's inertia."""
    from quadcosim.models.closed_loop import ClosedLoopConfig

    paper = closed_loop_config(load(REPO / "scenarios" / "paper.toml"))
    assert paper == ClosedLoopConfig()
    for name, scale in (("paper-inertia-plus20.toml", 1.2), ("paper-inertia-minus20.toml", 0.8)):
        variant = closed_loop_config(load(REPO / "scenarios" / name))
        scaled = paper.plant.with_inertia_scale(scale)
        for field in ("Ixx", "Iyy", "Izz"):
            assert getattr(variant.plant, field) == pytest.approx(getattr(scaled, field),
                                                                  rel=1e-15)
        assert dataclasses.replace(variant.plant, Ixx=0.004, Iyy=0.004, Izz=0.0084) == \
            paper.plant
        assert dataclasses.replace(variant, plant=paper.plant) == paper
