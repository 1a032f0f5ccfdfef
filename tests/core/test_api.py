"""The Python API (quadcosim.api, exported by ``import quadcosim``): each function against the
command it mirrors (the same bits as ``quadcosim run``'s results.csv), against independent
computations (closed-form poles, the report's numbers), and its errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

import quadcosim
from quadcosim.analysis import attitude as att
from quadcosim.analysis import esspc_loops as es
from quadcosim.cli import main
from quadcosim.models.parameters import ESSPCParameters, HinfParameters
from quadcosim.orchestrator.tables import read_table


def bits(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def short():
    return quadcosim.load_scenario("paper", stop_time=3.0)


def test_import_is_light_and_names_the_api():
    code = ("import sys, quadcosim\nprint(sorted(m for m in ('numpy', 'fmpy', 'control') "
            "if m in sys.modules), 'simulate' in dir(quadcosim))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[] True"
    for name in ("load_scenario", "simulate", "inprocess", "linear_models", "report",
                 "UserError", "SimulationError"):
        assert getattr(quadcosim, name).__doc__, name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        quadcosim.nope  # noqa: B018


def test_load_scenario_by_name_and_path_and_change_it(short):
    by_path = quadcosim.load_scenario("scenarios/paper.toml")
    assert by_path.name == short.name == "paper"
    assert by_path.stop_time == 40.0 and short.stop_time == 3.0
    heavier = short.with_changes({"plant.Ixx": 0.005, "mpc.N2_xy": 5}, stop_time=2.0)
    assert heavier.value("plant.Ixx") == 0.005 and heavier.value("mpc.N2_xy") == 5
    assert heavier.stop_time == 2.0 and short.value("plant.Ixx") == 0.004  # unchanged
    assert heavier.with_changes({"events": []}).events == ()
    assert "changes=" in repr(heavier) and "paper" in repr(heavier)


def test_changes_may_be_the_texts_of_set(short):
    """``quadcosim run --set`` texts, as the command passes them, mean what the mapping
    means; a bad one is reported naming it."""
    texts = quadcosim.load_scenario("paper", ["plant.Ixx=0.005", "mpc.N2_xy=5",
                                              "stop_time=3.0"])
    mapping = quadcosim.load_scenario("paper", {"plant.Ixx": 0.005, "mpc.N2_xy": 5},
                                      stop_time=3.0)
    assert texts.changes == mapping.changes
    assert texts.value("plant.Ixx") == mapping.value("plant.Ixx") == 0.005
    assert texts.value("mpc.N2_xy") == 5 and texts.stop_time == 3.0
    assert short.with_changes(["plant.m=0.8"]).value("plant.m") == 0.8
    with pytest.raises(quadcosim.UserError, match="the run length 0.5 s is not an integer"):
        quadcosim.load_scenario("paper", ["stop_time=0.5"])  # the E-SSPC's step is 0.2 s
    with pytest.raises(quadcosim.UserError, match="changes: expected a mapping"):
        short.with_changes("plant.m=0.8")  # one text, not a sequence of them


def test_with_changes_works_after_a_change_of_folder(short, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert short.source.is_absolute()
    assert short.with_changes(stop_time=1.0).stop_time == 1.0


@pytest.mark.parametrize("call, message", [
    (lambda s: s.with_changes({"plant.Ixx": "heavy"}), "Ixx is Real, expected a number"),
    (lambda s: s.with_changes({"plant.nope": 1.0}), "nope"),
    (lambda s: s.value("plant.nope"), "plant has no variable 'nope'"),
    (lambda s: s.value("nope"), "expected instance.variable"),
    (lambda s: quadcosim.load_scenario("no-such-scenario"), "no packaged scenario"),
    (lambda s: quadcosim.simulate(s, fmus="fast"), "fmus: expected one of 'pythonfmu'"),
    (lambda s: quadcosim.report(s, format="pdf"), "format: expected 'md' or 'html'"),
    (lambda s: quadcosim.linear_models(s, thrust=-1.0), "thrust: expected a finite number"),
])
def test_bad_input_is_a_user_error_never_a_system_exit(short, call, message):
    with pytest.raises(quadcosim.UserError, match=message):
        call(short)


def test_simulate_gives_the_bits_of_the_commands_results_file(tmp_path, project_fmus):
    """The paper's 40 s scenario: every column of the API's table equals quadcosim run's
    results.csv to the last bit; the DataFrame holds the same values."""
    assert main(["run", "paper", "--out", str(tmp_path / "cli"), "--no-progress",
                 "--no-plots"]) == 0
    time, columns = read_table(tmp_path / "cli" / "results.csv")
    result = quadcosim.simulate("paper")
    assert result.out_dir is None and result.files == [] and result.complete
    assert np.array_equal(bits(result.time), bits(time))
    assert list(result.columns) == list(columns)
    for name, values in columns.items():
        assert np.array_equal(bits(result[name]), bits(values)), name
    assert result.metrics["position"]["rmse_3d_m"] == pytest.approx(0.0197, abs=5e-5)
    frame = result.to_pandas()
    assert frame.index.name == "time" and list(frame.columns) == list(columns)
    assert np.array_equal(bits(frame["plant.psi"].to_numpy()), bits(columns["plant.psi"]))
    assert np.array_equal(bits(frame.index.to_numpy()), bits(time))
    with pytest.raises(KeyError, match="'plant.nope': no such column"):
        result["plant.nope"]


def test_simulate_writes_the_commands_files_when_asked(short, tmp_path):
    result = quadcosim.simulate(short, out=tmp_path / "run", plots=True, algorithm="jacobi")
    assert result.out_dir == tmp_path / "run"
    assert {"results.csv", "summary.json", "fig2_path_3d.png"} <= set(result.files)
    assert result.summary["algorithm"] == "jacobi"


def test_simulate_into_the_commands_folder_without_keeping_the_table(short, tmp_path):
    """``out=True``: the folder quadcosim run writes to by default (here the scenario's
    ``out``); ``table=False`` streams the table to results.csv only, as the command does."""
    scenario = short.with_changes({"out": str(tmp_path / "own"), "stop_time": 0.4})
    kept = quadcosim.simulate(scenario, out=tmp_path / "kept")
    streamed = quadcosim.simulate(scenario, out=True, table=False, plots=None)
    assert streamed.out_dir == tmp_path / "own" and streamed.time.size == 0
    assert streamed.columns == {} and "rows" in repr(streamed)
    assert "fig3_positions.png" in streamed.files  # plots=None: the scenario's record.plots
    assert (tmp_path / "own" / "results.csv").read_bytes() == \
        (tmp_path / "kept" / "results.csv").read_bytes()
    assert streamed.summary["metrics"] == kept.summary["metrics"]
    assert set(kept.files) == {"results.csv", "summary.json"}  # plots=False by default
    with pytest.raises(quadcosim.UserError, match="table: False only with out"):
        quadcosim.simulate(scenario, table=False)
    with pytest.raises(quadcosim.UserError, match="out: expected a folder"):
        quadcosim.simulate(scenario, out=3)


def test_export_ssp_writes_the_commands_archive(short, tmp_path, monkeypatch):
    import zipfile

    path = quadcosim.export_ssp(short, tmp_path / "short.ssp", connectors="connected")
    assert path == tmp_path / "short.ssp"
    with zipfile.ZipFile(path) as archive:
        assert "SystemStructure.ssd" in archive.namelist()
    monkeypatch.chdir(tmp_path)
    assert quadcosim.export_ssp(short) == Path("paper.ssp")  # the command's default name
    assert (tmp_path / "paper.ssp").is_file()
    with pytest.raises(quadcosim.UserError, match="connectors: expected one of all"):
        quadcosim.export_ssp(short, tmp_path / "x.ssp", connectors="some")


def test_inprocess_is_the_co_simulation_without_fmi(short):
    co, alone = quadcosim.simulate(short), quadcosim.inprocess(short)
    for state in ("x", "y", "z", "phi", "theta", "psi"):
        assert np.array_equal(bits(co[f"plant.{state}"]), bits(alone[f"plant.{state}"]))
    assert alone.metrics["position"]["unavailable"].startswith("the run ends at 3 s")
    assert alone.summary["wall_time_s"] > 0


def test_plot_returns_the_papers_figures(short):
    import matplotlib

    matplotlib.use("Agg")
    figures = quadcosim.simulate(short).plot()
    assert list(figures) == ["fig2_path_3d", "fig3_positions", "fig4_attitudes",
                             "fig5_inputs_disturbances"]
    assert len(figures["fig3_positions"].axes) == 3
    assert figures["fig2_path_3d"].axes[0].get_zlabel() == "z (m)"


def test_linear_models_are_named_python_control_systems_with_the_reports_numbers(short):
    models = quadcosim.linear_models(short)
    assert models.xy.state_labels == ["x_err", "u_err", "y_err", "v_err"]
    assert models.height.input_labels == ["U1_err"] and models.height.dt == 0.2
    assert models.attitude.input_labels == ["tau_d_phi", "tau_d_theta", "tau_d_psi"]
    params = ESSPCParameters()
    point = es.hover_point(params)
    for loop in ("height", "xy"):
        closed = getattr(models, f"{loop}_closed")
        radius = max(abs(control.poles(closed)))
        assert radius == pytest.approx(es.closed_loop_spectral_radius(loop, params, point),
                                       rel=1e-12)
    # the attitude loop's poles are the closed form of eq. 41's error dynamics
    assert att.max_relative_root_distance(control.poles(models.attitude),
                                          att.analytic_poles(HinfParameters())) < 1e-9
    # margins computed by the user with python-control are the report's design-loop ones
    for loop, system in (("height", models.height_loop), ("xy", models.xy_loop_x)):
        _, phase_margin, _, crossover = control.margin(system)
        expected = es.analyse_loop(loop, params, point).margins[0]
        assert phase_margin == pytest.approx(expected["phase_margin_deg"].number, rel=1e-9)
        assert crossover == pytest.approx(expected["gain_crossover_rad_s"].number, rel=1e-9)


def test_report_returns_what_the_command_writes(tmp_path):
    built = quadcosim.report("paper", out=tmp_path / "report", progress=False)
    verdicts = built.data["verdicts"]
    assert verdicts and all(v["verdict"] == "PASS" for v in verdicts)
    assert (tmp_path / "report" / "report.md").read_text(encoding="utf-8") == built.markdown()
    assert "<html" in built.html() and "data:image/png;base64," in built.html()
    assert built._repr_html_() == built.html()


def test_sweep_returns_the_commands_samples_and_uses_a_client_as_is(tmp_path):
    """Two samples of the packaged inertia campaign: the API's DataFrame has the command's
    rows (samples.csv), on an embedded cluster and on a client's cluster left running."""
    from distributed import Client, LocalCluster
    from distributed.security import Security

    from quadcosim.campaigns.execute import PLUGIN_NAME
    from quadcosim.campaigns.files import read_samples

    assert main(["sweep", "scenarios/campaigns/paper-inertia.toml", "--samples", "2",
                 "--workers", "1", "--out",
                 str(tmp_path / "cli"), "--no-progress", "--no-plots"]) == 0
    _, rows = read_samples(tmp_path / "cli" / "samples.csv")
    embedded = quadcosim.sweep("paper-inertia", samples=2, workers=1)
    assert list(embedded.index) == [0, 1] and list(embedded["status"]) == ["ok", "ok"]
    # the summary the command prints (its campaign.json), and no folder kept
    assert embedded.attrs["out_dir"] is None and embedded.attrs["files"] == []
    written = json.loads((tmp_path / "cli" / "campaign.json").read_text(encoding="utf-8"))
    assert embedded.attrs["summary"]["metrics"] == written["metrics"]
    assert embedded.attrs["summary"]["ok"] == written["ok"] == 2
    for row in rows:
        for name in ("plant.Ixx", "position.rmse_3d_m", "effort.integral_U1_squared_N2s"):
            assert embedded.loc[row["sample"], name] == row[name], name
    # a client is used as it is: this cluster speaks TLS with throw-away certificates that
    # only the client holds (a new client made from the scheduler's address could not connect)
    security = Security.temporary()
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None,
                      protocol="tls", security=security) as cluster, \
            Client(cluster, security=security) as client:
        assert client.scheduler.address.startswith("tls://")
        mine = quadcosim.sweep("paper-inertia", samples=2, client=client, out=tmp_path / "c")
        assert client.status == "running" and len(client.scheduler_info()["workers"]) == 1
        assert client.submit(sum, [1, 2]).result() == 3  # still the caller's, still open
        plugins = client.run_on_scheduler(lambda dask_scheduler: list(
            dask_scheduler.worker_plugins))
        assert PLUGIN_NAME not in plugins  # the campaign's FMU plugin is taken back
    assert (tmp_path / "c" / "samples.csv").is_file()
    assert mine.attrs["out_dir"] == tmp_path / "c"
    assert {"samples.csv", "campaign.json"} <= set(mine.attrs["files"])
    assert mine["position.rmse_3d_m"].tolist() == embedded["position.rmse_3d_m"].tolist()
    with pytest.raises(quadcosim.UserError, match="exclude each other"):
        quadcosim.sweep("paper-inertia", workers=1, scheduler="tcp://127.0.0.1:1")


@pytest.mark.parametrize("options, message", [
    ({"samples": 0}, "samples: expected an integer > 0, got 0"),
    ({"workers": 0}, "workers: expected an integer > 0, got 0"),
    ({"allowed_failures": -1}, "allowed_failures: expected an integer >= 0, got -1"),
    ({"retry_failed": True}, "retry_failed: only with resume"),
    ({"resume": True, "force": True, "out": "x"}, "resume and force exclude each other"),
    ({"resume": True}, "resume: only with out"),
    ({"campaign": None}, "give a campaign (a file or a packaged campaign's name), or a base"),
    ({"connect_timeout": 0}, "connect_timeout: expected a number of seconds in (0, 3600]"),
    ({"tls": {"ca_file": "ca.pem"}}, "tls: only with a tls:// scheduler"),
    ({"tls": {"ca": "ca.pem"}, "scheduler": "tls://127.0.0.1:1"}, "tls: unknown key 'ca'"),
    ({"out": 2.5}, "out: expected a folder"),
    ({"parameters": {"plant.Ixy": {"distribution": "uniform", "relative": 0.2}}},
     "'plant.Ixy' is not a Real parameter"),
])
def test_sweep_refuses_bad_input_before_any_cluster(options, message):
    """The checks the command's options get are the function's own (quadcosim sweep calls
    it): a UserError naming the argument, before a cluster starts."""
    arguments = {"campaign": "paper-inertia", **options}
    with pytest.raises(quadcosim.UserError, match=re.escape(message)):
        quadcosim.sweep(arguments.pop("campaign"), **arguments)

