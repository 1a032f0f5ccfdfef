"""``quadcosim report``: bad input is one line and exit 2; a full run writes consistent files."""

import json

import numpy as np
import pytest

from quadcosim.cli import main


@pytest.mark.parametrize("argv, fragment", [
    (["report", "nosuch.toml"], "nosuch.toml: scenario file not found"),
    (["report", "scenarios/does-not-exist.toml"], "does-not-exist.toml: scenario file not found"),
    (["report", "--thrust", "0"], "--thrust"),
    (["report", "--thrust", "-3.5"], "--thrust"),
    (["report", "--thrust", "nan"], "--thrust"),
    (["report", "--tilt", "95"], "--tilt"),
    (["report", "--tilt", "-90.5"], "--tilt"),
    (["report", "--tilt", "90"], "--tilt"),
    (["report", "--gamma", "0.5"], "--gamma"),
    (["report", "--tilt-limit", "120"], "--tilt-limit"),
])
def test_bad_input_is_one_line_and_exit_2(argv, fragment, capsys, tmp_path):
    code = main(argv + ["--out", str(tmp_path / "out"), "--no-progress"])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("quadcosim report: error:") and fragment in lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert not (tmp_path / "out").exists()


def test_a_scenario_the_report_cannot_analyse_is_a_clean_error(capsys, tmp_path):
    path = tmp_path / "other.toml"
    path.write_text("[scenario]\n")
    assert main(["report", str(path), "--no-progress", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "other.toml" in err[0] and "instances" in err[0]
    tiny = tmp_path / "tiny.toml"  # resolvable, but not the paper's structure
    tiny.write_text('stop_time = 1.0\n[instances.plant]\nfmu = "QuadrotorPlant"\n')
    assert main(["report", str(tiny), "--no-progress", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "instance 'mpc' must be the project's ESSPCController" in err[0]


def test_full_html_report(capsys, tmp_path):
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out), "--format", "html", "--no-progress"]) == 0
    data = json.loads((out / "report.json").read_text())
    html = (out / "report.html").read_text()
    assert html.count("src='data:image/png;base64,") == 9
    assert "src='http" not in html
    assert {p.name for p in out.glob("*.png")} >= {"esspc_pole_zero.png", "envelope.png",
                                                   "sample_time_sweep.png"}
    assert not list(out.glob(".*.tmp"))
    loops = data["esspc"]["loops"]
    assert loops["height"]["spectral_radius"] == pytest.approx(0.930814, abs=1e-6)
    assert loops["xy"]["spectral_radius"] == pytest.approx(0.928472, abs=1e-6)
    along = data["esspc"]["along_run"]
    assert along["instants"] == 200
    assert along["worst"]["xy"]["spectral_radius"] == pytest.approx(0.92906, abs=1e-4)
    a = data["attitude"]
    assert a["max_relative_pole_error_vs_analytic"] < 1e-9
    assert a["sampled"]["largest_stable_step_s"]["nominal"] == pytest.approx(3.7913e-3, abs=1e-7)
    assert a["cases"][0]["hinf_norm_omega_to_z"] == pytest.approx(1.0, abs=1e-7)
    table = data["esspc"]["sample_time_sweep"]
    np.testing.assert_allclose(table["recomputed_at_table_T"]["xy"],
                               table["paper_notes_table"]["xy"], atol=5.1e-4)
    assert data["scenario"] == "paper"
    assert [c["label"] for c in a["cases"]] == ["nominal", "inertia +20%", "inertia -20%"]
    assert [v["verdict"] for v in data["verdicts"]] == ["PASS"] * 8
    assert "paper x–y loop as closed" in html
    stdout = capsys.readouterr().out
    assert "report.html" in stdout and stdout.count("PASS") == 8


def test_report_analyses_the_scenario_it_is_given(capsys, tmp_path):
    """scenarios/enhanced.toml: its E-SSPC (T = 0.1 s, N = 14, lead, observer), verdicts of
    the enhanced loops as closed."""
    out = tmp_path / "enhanced"
    assert main(["report", "enhanced", "--out", str(out),
                 "--no-progress"]) == 0
    data = json.loads((out / "report.json").read_text())
    assert data["scenario"] == "enhanced"
    assert data["esspc"]["parameters"]["sample_time"] == 0.1
    assert data["esspc"]["parameters"]["N2_xy"] == 14
    names = [v["loop"] for v in data["verdicts"]]
    assert any(n.startswith("enhanced x–y loop as closed") for n in names)
    assert all(v["verdict"] == "PASS" for v in data["verdicts"])


def test_markdown_report_at_an_operating_point(tmp_path):
    out = tmp_path / "md"
    assert main(["report", "--out", str(out), "--thrust", "3.0", "--tilt", "-60",
                 "--no-progress"]) == 0
    data = json.loads((out / "report.json").read_text())
    assert data["esspc"]["operating_point"]["U1"] == 3.0
    assert data["esspc"]["operating_point"]["phi"] == pytest.approx(-np.pi / 3)
    text = (out / "report.md").read_text()
    assert "![esspc_bode.png](esspc_bode.png)" in text
    assert (out / "esspc_bode.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
