"""The figure writers leave the caller's matplotlib alone: no backend switched, no rcParams
changed, no pyplot figure left behind, and the PNG files still come out; ``Result.plot()``
draws in the caller's backend (a notebook's inline backend shows its figures).

Each case runs in a child process that selects a backend first, as a notebook
(``%matplotlib inline``) or a script would, then imports and uses every module that draws
figures: the paper's figures (``plot_results`` and a run with ``plots``), the stability
report's (analysis.plots), docs/tracking.md's (analysis.tracking) and a campaign's
(campaigns.report), then ``Result.plot()``.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ..conftest import REPO

CHILD = r'''
import json, sys
from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use(sys.argv[1])
import matplotlib.pyplot as plt
import numpy as np

out = Path(sys.argv[2])
backend = matplotlib.get_backend()
style = {k: v for k, v in matplotlib.rcParams.items() if k != "backend"}
report = {"backend": backend, "steps": {}}


def check(step, files=()):
    """After each step: the backend and the style as they were, no pyplot figure made,
    and the files written (PNG, not empty)."""
    changed = sorted(k for k, v in matplotlib.rcParams.items()
                     if k != "backend" and str(v) != str(style[k]))
    sizes = {}
    for f in files:
        data = Path(f).read_bytes()
        sizes[Path(f).name] = len(data) if data.startswith(b"\x89PNG\r\n\x1a\n") else -1
    report["steps"][step] = {"backend": matplotlib.get_backend(), "rc_changed": changed,
                             "pyplot_figures": plt.get_fignums(), "files": sizes}


import quadcosim
from quadcosim.analysis import plots, tracking
from quadcosim.campaigns import report as campaign_report
from quadcosim.paper import figures
check("import")

t = np.linspace(0.0, 40.0, 801)
columns = {f"plant.{a}": np.sin(t / (2 + i)) for i, a in enumerate(
    ("x", "y", "z", "phi", "theta", "psi"))}
columns.update({f"hinf.{a}_d": np.cos(t) / 10 for a in ("phi", "theta", "psi")})
columns.update({f"hinf.tau_{a}": np.sin(t) / 20 for a in ("phi", "theta", "psi")})
columns["mpc.U1"] = 7.0 + np.sin(t)
columns["plant.dist_tau_phi"] = np.where(t > 15.0, 1.0, 0.0)
names = figures.plot_results(out / "paper", t, columns)
check("paper.figures.plot_results", [out / "paper" / n for n in names])

pngs = {"envelope.png": plots.envelope(SimpleNamespace(
            tilt=np.linspace(0, 1.2, 20), radius_height=np.linspace(0.8, 0.95, 20),
            thrust=np.linspace(1, 20, 20), radius_xy=np.linspace(0.9, 0.8, 20)),
            {"tilt_deg_max": 10.0, "U1_min": 6.0, "U1_max": 9.0}),
        "attitude_poles.png": plots.attitude_poles(
            [SimpleNamespace(label="nominal", poles=np.array([-300.0, -2 + 1j, -2 - 1j]))],
            np.array([-300.0, -2 + 1j, -2 - 1j]))}
out.joinpath("report").mkdir()
for name, data in pngs.items():
    out.joinpath("report", name).write_bytes(data)
check("analysis.plots", [out / "report" / n for n in pngs])

cases = [s for _, p, e in tracking.TRACKING_CASES for s in (p, e)] + [
    s for s, _ in tracking.LIMIT_CASES]
runs = {}
for case in cases:
    c = dict(columns)
    c.update({f"plant.rotor_thrust_{r}": 2.0 + np.sin(t + r) for r in range(1, 5)})
    c.update({f"wind.wind_{a}": np.cos(t) for a in "xyz"})
    runs[case] = {"scenario": case, "time": t, "columns": c}
out.joinpath("tracking").mkdir()
for name, data in tracking.figures(runs).items():
    out.joinpath("tracking", name).write_bytes(data)
check("analysis.tracking.figures", sorted(out.joinpath("tracking").iterdir()))

campaign_dir = out / "campaign"
campaign_dir.mkdir()
rows = [{"sample": i, "key": f"k{i}", "status": "ok", "plant.Ixx": 0.004 + 1e-4 * i,
         "position.rmse_3d_m": 0.02 + 1e-3 * i} for i in range(4)]
with open(campaign_dir / "trajectories.jsonl", "w") as f:
    for row in rows:
        f.write(json.dumps({"key": row["key"], "time": [0.0, 1.0, 2.0],
                            **{a: [0.0, 0.1 * row["sample"], 0.2] for a in "xyz"}}) + "\n")
plan = SimpleNamespace(campaign=SimpleNamespace(
    name="backend", metrics=["position.rmse_3d_m"], unavailable={},
    parameters=[SimpleNamespace(name="plant.Ixx", nominal=0.004)]))
names = campaign_report.write_plots(plan, SimpleNamespace(rows=rows, out_dir=campaign_dir))
check("campaigns.report.write_plots", [campaign_dir / n for n in names])

short = quadcosim.load_scenario("paper", stop_time=2.0)
result = quadcosim.simulate(short, out=out / "run", plots=True)
check("simulate(plots=True)", [out / "run" / n for n in result.files if n.endswith(".png")])
shown = result.plot()
report["plot"] = {"names": list(shown), "numbers": [f.number for f in shown.values()],
                  "canvas": {n: type(f.canvas).__module__ for n, f in shown.items()}}
check("Result.plot")
print(json.dumps(report))
'''

PAPER_FIGURES = ["fig2_path_3d.png", "fig3_positions.png", "fig4_attitudes.png",
                 "fig5_inputs_disturbances.png"]


@pytest.mark.parametrize("backend, canvas", [
    ("svg", "matplotlib.backends.backend_svg"),
    # the backend of a notebook's %matplotlib inline (matplotlib-inline, ipykernel's)
    ("module://matplotlib_inline.backend_inline", "matplotlib.backends.backend_agg"),
])
def test_figure_writers_keep_the_callers_backend_and_style(backend, canvas, tmp_path,
                                                           project_fmus):
    done = subprocess.run([sys.executable, "-c", CHILD, backend, str(tmp_path)],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["backend"] == backend
    expected_files = {
        "import": [], "paper.figures.plot_results": PAPER_FIGURES,
        "analysis.plots": ["attitude_poles.png", "envelope.png"],
        "analysis.tracking.figures": ["feedforward-error.png", "figure-eight.png",
                                      "limits-antiwindup.png", "limits-lost-rotor.png",
                                      "limits-step-qp.png", "wind.png"],
        "campaigns.report.write_plots": ["metrics.png", "metrics_vs_parameters.png",
                                         "trajectory_envelope.png"],
        "simulate(plots=True)": PAPER_FIGURES,
    }
    for step, files in expected_files.items():
        seen = report["steps"][step]
        assert seen["backend"] == backend, step
        assert seen["rc_changed"] == [], step
        assert seen["pyplot_figures"] == [], f"{step} left figures in pyplot"
        assert sorted(seen["files"]) == sorted(files), step
        assert all(size > 1000 for size in seen["files"].values()), (step, seen["files"])
    # Result.plot(): pyplot figures of the caller's backend, which a notebook shows
    plot = report["plot"]
    assert plot["names"] == [name.removesuffix(".png") for name in PAPER_FIGURES]
    assert report["steps"]["Result.plot"]["pyplot_figures"] == plot["numbers"]
    assert set(plot["canvas"].values()) == {canvas}
    assert report["steps"]["Result.plot"]["backend"] == backend
    assert report["steps"]["Result.plot"]["rc_changed"] == []


def test_no_library_module_selects_a_backend():
    """No module of the project calls ``matplotlib.use`` or changes ``rcParams`` globally
    (a test may: it owns its process)."""
    from ..conftest import project_modules

    offenders = []
    for name, path in project_modules().items():
        text = path.read_text(encoding="utf-8")
        for needle in ("matplotlib.use(", "rcParams.update(", "plt.switch_backend(",
                       "pyplot.switch_backend("):
            if needle in text:
                offenders.append(f"{name}: {needle}")
    assert offenders == []


def test_the_figure_files_need_no_pyplot(tmp_path):
    """A run's PNG files are drawn on Agg canvases of their own: writing them imports no
    pyplot (≈ 0.02–0.03 s of every ``quadcosim run`` with figures), so nothing of the
    caller's pyplot state is touched either."""
    child = (
        "import sys\n"
        "import quadcosim\n"
        "result = quadcosim.simulate(quadcosim.load_scenario('paper', stop_time=2.0),\n"
        f"                           out={str(tmp_path / 'run')!r}, plots=True)\n"
        "pngs = [n for n in result.files if n.endswith('.png')]\n"
        "assert len(pngs) == 4, pngs\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n")
    done = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True,
                          cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
