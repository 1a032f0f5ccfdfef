"""The command line: every sub-command with --help; --help is light; errors are one line."""

import importlib
import json
import subprocess
import sys

import pytest

from quadcosim.cli import SUBCOMMANDS, main


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_subcommand_exists_and_has_help(name, capsys):
    module = importlib.import_module(SUBCOMMANDS[name][0])
    assert callable(module.add_arguments) and callable(module.main)
    with pytest.raises(SystemExit) as info:
        main([name, "--help"])
    assert info.value.code == 0
    assert "usage: quadcosim " + name in capsys.readouterr().out


def test_version_is_the_installed_one(capsys):
    from importlib.metadata import version

    import quadcosim

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out == f"quadcosim {quadcosim.__version__}\n"
    assert version("quadcosim") == quadcosim.__version__


@pytest.mark.parametrize("argv", [[]] + [[name] for name in sorted(SUBCOMMANDS)])
def test_help_is_plain_text_without_docstring_markup(argv, capsys):
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    out = capsys.readouterr().out
    assert "``" not in out and ":func:" not in out and ":class:" not in out, out


def test_plain_text_drops_each_kind_of_markup():
    from quadcosim.cli import plain_text

    assert plain_text("``quadcosim run``: see :func:`~a.b` and :class:`C`, *not* a*b") == \
        "quadcosim run: see a.b and C, not a*b"


def test_help_imports_neither_numpy_nor_fmpy():
    """Building the whole parser (every sub-command's options) stays light."""
    code = ("import sys\nfrom quadcosim.cli import build_parser\nbuild_parser()\n"
            "print(sorted(m for m in ('numpy', 'fmpy', 'matplotlib', 'distributed', 'control')"
            " if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[]"


@pytest.mark.parametrize("argv, fragment", [
    (["run", "--algorithm", "fast"], "argument --algorithm: invalid choice: 'fast'"),
    (["nonsense"], "argument COMMAND: invalid choice: 'nonsense'"),
    (["sweep", "--workers", "two"], "argument --workers: invalid int value: 'two'"),
    ([], "the following arguments are required: COMMAND"),
])
def test_argument_errors_are_one_line_exit_2(argv, fragment, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert fragment in err and "usage:" not in err


def test_inprocess_prints_the_table_and_writes_json(tmp_path, capsys):
    assert main(["inprocess", "--json", str(tmp_path / "m.json")]) == 0
    out = capsys.readouterr().out
    assert "| paper |" in out and "| paper-inertia-plus20 |" in out
    data = json.loads((tmp_path / "m.json").read_text())
    assert set(data["metrics"]) == {"paper", "paper-inertia-plus20", "paper-inertia-minus20"}
    for m in data["metrics"].values():
        assert m["position"]["rmse_3d_m"] < 0.05


def test_a_closed_stdout_ends_quietly_not_in_an_internal_error():
    """``quadcosim scenarios | head -1``: the reader goes away; no traceback, exit 141."""
    process = subprocess.Popen([sys.executable, "-m", "quadcosim", "scenarios", "--paths"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # before it writes: its first write meets a closed pipe
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=60) == 141 and stderr == "", stderr
