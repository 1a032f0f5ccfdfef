"""The packaged scenarios (quadcosim.paper.catalogue) and where commands write by default
(quadcosim.places): names, the lookup order, ``quadcosim init``'s copy with its relative paths,
and the results folder inside and outside a project folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from quadcosim.cli import main
from quadcosim.errors import UserError
from quadcosim.paper import catalogue
from quadcosim.paper.project import load
from quadcosim.places import is_project_folder, results_root, user_folder

from ..conftest import REPO, SCENARIOS


def test_every_scenario_file_of_the_repository_is_packaged_with_its_kind_and_description():
    files = {f.name: f for f in catalogue.packaged_files()}
    on_disk = {p.relative_to(SCENARIOS).with_suffix("").as_posix()
               for p in SCENARIOS.rglob("*.toml")}
    assert set(files) == on_disk
    assert catalogue.folder().resolve() == SCENARIOS.resolve()
    assert files["paper"].kind == "scenario" and "IFAC 2008" in files["paper"].description
    assert files["campaigns/paper-inertia"].kind == "campaign"
    assert files["tracking/slalom-enhanced"].kind == "scenario"
    assert all(f.description for f in files.values()), [n for n, f in files.items()
                                                        if not f.description]


@pytest.mark.parametrize("text, expected", [
    ("paper", "paper.toml"), ("enhanced", "enhanced.toml"),
    ("circle-enhanced", "tracking/circle-enhanced.toml"),
    ("tracking/circle-enhanced", "tracking/circle-enhanced.toml"),
    ("limits/lost-rotor", "limits/lost-rotor.toml"),
])
def test_a_name_finds_the_packaged_file(text, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert catalogue.find(text) == catalogue.folder() / expected


def test_a_campaign_is_found_only_as_a_campaign(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert catalogue.find("paper-inertia", kind="campaign").name == "paper-inertia.toml"
    with pytest.raises(UserError, match="no packaged scenario of that name"):
        catalogue.find("paper-inertia")


def test_an_existing_path_wins_then_the_working_folders_scenarios(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text("")  # a file named like a scenario is that file
    assert catalogue.find("paper") == Path("paper")
    (tmp_path / "paper").unlink()
    local = tmp_path / "scenarios" / "paper.toml"
    local.parent.mkdir()
    local.write_text('name = "mine"\ndescription = "my copy"\n')
    assert catalogue.find("paper").resolve() == local
    assert catalogue.default_scenario().resolve() == local
    assert catalogue.find("enhanced") == catalogue.folder() / "enhanced.toml"


def test_unknown_and_ambiguous_names_are_one_line_errors(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError, match=r"^nope: no such scenario file, .*quadcosim scenarios"):
        catalogue.find("nope")
    assert catalogue.find("nope.toml") == Path("nope.toml")  # a path: the loader names it
    for name in ("a/same", "b/same"):
        path = tmp_path / "scenarios" / f"{name}.toml"
        path.parent.mkdir(parents=True)
        path.write_text('extends = "x.toml"\n')
    with pytest.raises(UserError, match="more than one scenario has that name: a/same, b/same"):
        catalogue.find("same")


def test_init_copies_the_tree_so_that_relative_paths_still_resolve(tmp_path, monkeypatch):
    written = catalogue.copy_out(tmp_path / "project")
    assert len(written) == len(list(SCENARIOS.rglob("*.toml"))) + \
        len(list(SCENARIOS.rglob("*.csv")))
    copied = tmp_path / "project" / "scenarios"
    monkeypatch.chdir(tmp_path / "project")
    # extends = "paper.toml" and the slalom's way-point file, relative to the copies
    enhanced = load(copied / "enhanced.toml")
    assert enhanced.stop_time == 40.0 and enhanced.instances["mpc"].value("N2_xy") == 14
    slalom = load(copied / "tracking" / "slalom-enhanced.toml")
    assert Path(slalom.instances["mpc"].value("waypoints_file")) == \
        (copied / "tracking" / "slalom.csv").resolve()
    assert is_project_folder(tmp_path / "project")
    assert results_root() == Path("results")
    with pytest.raises(UserError, match="exists already .*--force"):
        catalogue.copy_out(tmp_path / "project")
    assert len(catalogue.copy_out(tmp_path / "project", force=True)) == len(written)


def test_results_go_to_the_users_data_folder_outside_a_project_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    assert not is_project_folder(tmp_path)
    assert results_root() == tmp_path / "data" / "quadcosim" / "results"
    monkeypatch.setenv("XDG_DATA_HOME", "relative/ignored")  # the XDG rule: absolute only
    assert user_folder("XDG_DATA_HOME", ".local/share") == \
        Path.home() / ".local" / "share" / "quadcosim"
    assert is_project_folder(REPO)


def test_the_commands_list_copy_and_run_packaged_scenarios(tmp_path, monkeypatch, capsys,
                                                           project_fmus):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("scenarios:\n") and "\ncampaigns:\n" in out
    assert "  tracking/helix-wind-enhanced " in out and "  campaigns/paper-inertia " in out
    assert main(["run", "step-enhanced", "--set", "stop_time=0.5", "--no-progress",
                 "--no-plots"]) == 0
    summary = tmp_path / "data" / "quadcosim" / "results" / "step-enhanced" / "summary.json"
    assert json.loads(summary.read_text())["status"] == "complete"
    capsys.readouterr()
    assert main(["init", "copy"]) == 0
    count = len([p for p in SCENARIOS.rglob("*") if p.suffix in (".toml", ".csv")])
    assert capsys.readouterr().out.startswith(f"wrote {count} files into copy/scenarios/")
    assert (tmp_path / "copy" / "scenarios" / "paper.toml").is_file()
    assert main(["init", "copy"]) == 2
    assert "exists already" in capsys.readouterr().err
