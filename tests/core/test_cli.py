"""The command line: every sub-command is there with --help; inprocess writes its metrics."""

import json

import pytest

from quadcosim.cli import SUBCOMMANDS, _load, main


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_subcommand_exists_and_has_help(name, capsys):
    assert _load(SUBCOMMANDS[name][0]) is not None, f"{SUBCOMMANDS[name][0]} is missing"
    with pytest.raises(SystemExit) as info:
        main([name, "--help"])
    assert info.value.code == 0
    assert "usage: quadcosim " + name in capsys.readouterr().out


def test_inprocess_prints_the_table_and_writes_json(tmp_path, capsys):
    assert main(["inprocess", "--json", str(tmp_path / "m.json")]) == 0
    out = capsys.readouterr().out
    assert out.count("| inertia ") == 2 and "| nominal |" in out
    data = json.loads((tmp_path / "m.json").read_text())
    assert set(data["metrics"]) == {"nominal", "inertia +20%", "inertia -20%"}
    for m in data["metrics"].values():
        assert m["position"]["rmse_3d_m"] < 0.05
