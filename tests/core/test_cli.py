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


class _ThroughTheAPI(Exception):
    pass


@pytest.mark.parametrize("argv, calls", [
    (["run", "paper", "--set", "stop_time=0.4", "--no-plots"],
     {"load_scenario": (("paper", ["stop_time=0.4"]), {"algorithm": None, "fmus": None}),
      "simulate": ((), {"out": True, "plots": False, "html": None, "table": False})}),
    (["run"], {"load_scenario": (("paper", []), {})}),
    (["inprocess", "paper-inertia-plus20"],
     {"load_scenario": (("paper-inertia-plus20",), {}), "inprocess": ((), {})}),
    (["report", "paper", "--format", "html", "--tilt", "10"],
     {"report": (("paper", []), {"format": "html", "tilt": 0.17453292519943295})}),
    (["sweep", "paper-inertia", "--samples", "2", "--no-plots"],
     {"sweep": (("paper-inertia",), {"samples": 2, "out": True, "plots": False})}),
    (["export-ssp", "paper", "--connectors", "connected"],
     {"load_scenario": (("paper", []), {}),
      "export_ssp": ((), {"connectors": "connected"})}),
])
def test_every_command_is_a_call_of_the_api(argv, calls, monkeypatch, capsys):
    """Each command hands its options to the Python API's function (quadcosim.api), so the
    two cannot disagree: the functions are replaced here by recorders that let the call
    through (load_scenario) or stop it (the run itself), and the arguments are compared."""
    import quadcosim.api as api

    seen = {}
    last = list(calls)[-1]
    for name in calls:
        real = getattr(api, name)

        def recorder(*args, _name=name, _real=real, **kwargs):
            seen[_name] = (args, kwargs)
            if _name == last:
                raise _ThroughTheAPI(_name)
            return _real(*args, **kwargs)

        monkeypatch.setattr(api, name, recorder)
    with pytest.raises(_ThroughTheAPI):
        main_of(argv)
    for name, (args, kwargs) in calls.items():
        got_args, got_kwargs = seen[name]
        assert tuple(got_args[:len(args)]) == args, (name, got_args)
        for key, value in kwargs.items():
            assert got_kwargs[key] == value, (name, key, got_kwargs[key])


def main_of(argv):
    """The command's ``main`` without quadcosim.cli.main's error handling (which would turn
    the recorder's exception into an internal error)."""
    from quadcosim.cli import build_parser

    args = build_parser().parse_args(argv)
    return args._main(args)

