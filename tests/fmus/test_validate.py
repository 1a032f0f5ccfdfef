"""``quadcosim validate``: broken archives are problems on one line each, never a traceback;
``--no-run`` checks without running the FMU's code; a swapped model description is caught."""

from __future__ import annotations

import pytest

from quadcosim.cli import main

from ..conftest import copy_archive


def _validate(capsys, *argv):
    code = main(["validate", *map(str, argv)])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out and not captured.err, captured.err
    return code, captured.out


def test_project_fmus_pass_static_and_run_checks(capsys, project_fmus):
    code, out = _validate(capsys, *project_fmus.values())
    assert code == 0 and out.count("no problems") == len(project_fmus)
    code, out = _validate(capsys, "--no-run", *project_fmus.values())
    assert code == 0 and out.count("quadcosim static checks") == len(project_fmus)


@pytest.mark.parametrize("case, expected", [
    ("not a zip", "not an FMU: not a zip archive"),
    ("no description", "not an FMU: no modelDescription.xml"),
    ("no binaries", "no binary for this platform (binaries/linux64/QuadrotorPlant.so)"),
    ("swapped guid", "the GUID of modelDescription.xml"),
])
def test_a_broken_fmu_is_a_problem_line(case, expected, capsys, project_fmus, tmp_path):
    plant = project_fmus["QuadrotorPlant"]
    path = tmp_path / "broken.fmu"
    if case == "not a zip":
        path.write_text("this is not an FMU\n")
    elif case == "no description":
        copy_archive(plant, path, drop=("modelDescription.xml",))
    elif case == "no binaries":
        copy_archive(plant, path, drop=("binaries/",))
    else:
        def edit(name, data):
            if name != "modelDescription.xml":
                return data
            text = data.decode()
            start = text.index('guid="') + 6
            return (text[:start] + ("0" if text[start] != "0" else "1") + text[start + 1:]
                    ).encode()
        copy_archive(plant, path, edit=edit)
    code, out = _validate(capsys, path)
    assert code == 1 and "1 problem(s)" in out and expected in out, out


def test_no_run_does_not_load_the_binary(capsys, project_fmus, tmp_path):
    """A binary that cannot load: the static checks pass with --no-run, the run fails."""
    path = copy_archive(project_fmus["QuadrotorPlant"], tmp_path / "bad-binary.fmu",
                        edit=lambda name, data: b"not an ELF file" if name.endswith(
                            "QuadrotorPlant.so") else data)
    code, out = _validate(capsys, "--no-run", path)
    assert code == 0, out
    code, out = _validate(capsys, path)
    assert code == 1 and "runtime smoke test failed" in out, out


def test_a_missing_file_is_bad_input(capsys, tmp_path):
    assert main(["validate", str(tmp_path / "none.fmu")]) == 2
    err = capsys.readouterr().err
    assert err.strip().endswith("none.fmu: no such FMU file") and len(err.splitlines()) == 1
