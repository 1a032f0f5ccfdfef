"""Fixtures of the campaign tests: a 2 s scenario on private copies of the FMUs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

# The paper's loop, 2 s long, with two moment steps inside the run so that every metric
# exists. The FMUs are referenced by relative path so that a test can delete the folder
# (scenario and FMUs) and prove that workers need none of the driver's files.
SHORT_SCENARIO = """
name = "short"
stop_time = 2.0
step = 0.001
connections = ["plant -> mpc", "plant -> hinf", "mpc -> hinf", "mpc.U1 -> plant.U1",
               "hinf -> plant"]

[instances.plant]
fmu = "fmus/QuadrotorPlant.fmu"
step = 0.001

[instances.mpc]
fmu = "fmus/ESSPCController.fmu"
step = 0.2
sampled_data = true
parameters = { sample_time = 0.2, trajectory = "helix" }

[instances.hinf]
fmu = "fmus/HinfAttitudeController.fmu"
step = 0.001
sampled_data = true
parameters = { sample_time = 0.001 }

[[events]]
time = 0.5
variable = "plant.dist_tau_psi"
action = "set"
value = 0.5

[[events]]
time = 1.0
variable = "plant.dist_tau_phi"
action = "set"
value = 1.0

[metrics]
window = [0.5, 2.0]
"""


def make_short_scenario(folder: Path, project_fmus: dict[str, Path]) -> Path:
    """``folder/short.toml`` with copies of the FMUs in ``folder/fmus/``."""
    (folder / "fmus").mkdir(parents=True, exist_ok=True)
    for name, path in project_fmus.items():
        shutil.copy(path, folder / "fmus" / f"{name}.fmu")
    scenario = folder / "short.toml"
    scenario.write_text(SHORT_SCENARIO, encoding="utf-8")
    return scenario


@pytest.fixture
def short_scenario(tmp_path, project_fmus) -> Path:
    return make_short_scenario(tmp_path / "scenario", project_fmus)


def _comparable(rows: list[dict]) -> list[dict]:
    """Table rows without what legitimately differs between runs (timing, worker name)."""
    def exact(value):  # NaN == NaN here; floats compared bit for bit through their hex form
        return value.hex() if isinstance(value, float) else value

    return [{k: exact(v) for k, v in row.items() if k not in ("wall_time_s", "worker")}
            for row in rows]


@pytest.fixture
def comparable():
    """``comparable(rows)``: rows without timing and worker name, floats as exact hex."""
    return _comparable
