"""Build caching by content hash, and the build/validate command lines."""

from __future__ import annotations

import zipfile

from quadcosim.cli import main
from quadcosim.fmus import build

from ..conftest import copy_archive


def test_the_build_command_writes_every_fmu_and_rebuilds_only_on_a_change(
        tmp_path, monkeypatch, capsys):
    """``quadcosim build --flavour pythonfmu --out DIR`` writes each FMU there, each passes
    the static checks (the run checks are test_validate's); a second build is skipped, and a
    changed source rebuilds every FMU. (One first build serves both: it is this file's
    slowest step.)"""
    assert main(["build", "--flavour", "pythonfmu", "--out", str(tmp_path)]) == 0
    built = capsys.readouterr().out.splitlines()
    assert sum(line.startswith("built") for line in built) == len(build.FMUS), built
    paths = {name: tmp_path / f"{name}.fmu" for name in build.FMUS}
    assert not list(tmp_path.glob("native"))  # no native FMU with --flavour pythonfmu
    assert main(["validate", "--no-run", *map(str, paths.values())]) == 0
    assert capsys.readouterr().out.count("no problems") == len(build.FMUS)

    lines = []
    stamps = {name: p.stat().st_mtime_ns for name, p in paths.items()}
    build.build_all(tmp_path, log=lines.append)
    assert all("up to date" in line for line in lines) and len(lines) == len(build.FMUS)
    assert stamps == {name: p.stat().st_mtime_ns for name, p in paths.items()}

    extra = tmp_path / "changed_source.py"
    extra.write_text("# a changed source\n")
    original = build.source_files
    monkeypatch.setattr(build, "source_files", lambda: original() + [extra])
    lines.clear()
    build.build_all(tmp_path, log=lines.append)
    assert sum(line.startswith("built") for line in lines) == len(build.FMUS)
    digest = build.content_hash()
    for name, p in paths.items():
        assert build.built_hash(p) == digest
        with zipfile.ZipFile(p) as zf:
            names = zf.namelist()
        assert f"resources/{build.bundle_package(name, digest)}/models/plant.py" in names
        assert not any(n.startswith("binaries/win64") for n in names)


def broken_copy(source, target, old: bytes, new: bytes):
    def edit(name: str, data: bytes) -> bytes:
        if name != "modelDescription.xml":
            return data
        assert old in data
        return data.replace(old, new, 1)

    return copy_archive(source, target, edit=edit)


def test_validate_reports_a_broken_fmu(tmp_path, fmus, capsys):
    undefined_unit = broken_copy(fmus["QuadrotorPlant"], tmp_path / "unit.fmu",
                                 b'declaredType="MomentOfInertia" unit="kg.m2"',
                                 b'declaredType="MomentOfInertia" unit="kg.m3"')
    no_description = broken_copy(fmus["QuadrotorPlant"], tmp_path / "description.fmu",
                                 b' description="Total rotor thrust along the body z axis"', b"")
    assert main(["validate", str(undefined_unit), str(no_description)]) == 1
    out = capsys.readouterr().out
    assert 'The unit "kg.m3" of variable "Ixx"' in out
    assert 'variable "U1" has no description' in out


def test_instantiating_an_fmu_first_does_not_break_a_later_build(fmus, tmp_path):
    """In a fresh interpreter: an FMU instantiated before the host imports pythonfmu leaves
    sys.path as it was, and a build afterwards still ships pythonfmu's library."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import sys, zipfile
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        path = {str(fmus["HinfAttitudeController"])!r}
        md = read_model_description(path)
        before = list(sys.path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="h")
        fmu.instantiate()
        assert sys.path == before, set(sys.path) - set(before)
        from quadcosim.fmus.build import build_all
        for p in build_all({str(tmp_path)!r}).values():
            names = zipfile.ZipFile(p).namelist()
            assert "binaries/linux64/pythonfmu-export.so" in names, (p, names)
        print("ok")
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
