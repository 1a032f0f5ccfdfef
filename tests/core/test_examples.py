"""The API page and the example notebooks (issue 21).

* The API page (docs/api/, Sphinx with numpydoc) builds with warnings as errors and nitpicky
  cross-references (``-W --keep-going -n``, what ``make docs`` runs), and lists every public
  name of ``quadcosim`` and ``quadcosim.api`` and every public method and property of the
  API's classes; its examples page names every notebook.
* Every notebook of examples/ is committed cleared (no outputs), and runs with nbclient in a
  Python 3 kernel of this interpreter (the project's virtual environment) from examples/,
  within a time budget, without an error output or a line on stderr, drawing at least one
  figure (an image/png output), and every cell that draws one shows it. The executed
  copies and each notebook's run time (kernel start included) go to build/examples/
  (``run-times.json``); the times are printed at the end of the test session's output.
"""

from __future__ import annotations

import inspect
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

import quadcosim
from quadcosim import api

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs" / "api"
EXAMPLES = REPO / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))
EXECUTED = REPO / "build" / "examples"
#: The Sphinx options of ``make docs``: warnings are errors, every reference must resolve.
SPHINX_OPTIONS = ["-W", "--keep-going", "-n", "-b", "html"]
#: Seconds one cell may run, and the whole notebook (each takes 5-20 s here).
CELL_TIMEOUT_S = 120
NOTEBOOK_BUDGET_S = 120
KERNEL = "quadcosim-examples"
#: A cell whose source matches draws a figure, and must show it (an image/png output).
DRAWS = re.compile(r"plt\.(subplots|figure)\(|\.plot\(\)|bode_plot\(|display\(Image\(")

_run_times: dict[str, float] = {}


def build_api_page(out: Path) -> subprocess.CompletedProcess:
    """Sphinx on docs/api into ``out/html`` (doctrees in ``out/doctrees``)."""
    return subprocess.run([sys.executable, "-m", "sphinx", *SPHINX_OPTIONS, "-q",
                           "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
                          capture_output=True, text=True, timeout=600, cwd=REPO)


def test_api_page_builds_without_warnings_and_lists_every_public_name(tmp_path):
    done = build_api_page(tmp_path)
    assert done.returncode == 0 and not done.stderr.strip(), done.stderr
    page = (tmp_path / "html" / "reference.html").read_text(encoding="utf-8")
    anchors = set(re.findall(r'<dt class="sig[^"]*" id="([^"]+)"', page))
    expected = {f"quadcosim.{name}" for name in quadcosim.__all__}
    expected |= {f"quadcosim.{name}" if name in quadcosim.__all__ else f"quadcosim.api.{name}"
                 for name in api.__all__}
    for name in api.__all__:
        obj = getattr(api, name)
        if inspect.isclass(obj) and not issubclass(obj, Exception):
            expected |= {f"quadcosim.{name}.{member}" for member, value in vars(obj).items()
                         if not member.startswith("_")
                         and (inspect.isfunction(value) or isinstance(value, property))}
    assert expected - anchors == set(), "documented nowhere on the API page"
    examples = (tmp_path / "html" / "examples.html").read_text(encoding="utf-8")
    assert [p.name for p in NOTEBOOKS if p.name not in examples] == []
    index = (tmp_path / "html" / "index.html").read_text(encoding="utf-8")
    assert 'href="reference.html"' in index and 'href="examples.html"' in index


@pytest.fixture(scope="module")
def kernel_specs(tmp_path_factory) -> KernelSpecManager:
    """A kernel spec that runs this interpreter's ipykernel, found before any other (so no
    ``python3`` kernel installed elsewhere on the machine is used)."""
    kernels = tmp_path_factory.mktemp("jupyter") / "kernels"
    (kernels / KERNEL).mkdir(parents=True)
    (kernels / KERNEL / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (quadcosim)", "language": "python"}), encoding="utf-8")
    return KernelSpecManager(kernel_dirs=[str(kernels)])


@pytest.fixture(scope="module", autouse=True)
def run_times(request):
    """Writes build/examples/run-times.json and prints the notebooks' run times."""
    yield _run_times
    if not _run_times:
        return
    EXECUTED.mkdir(parents=True, exist_ok=True)
    (EXECUTED / "run-times.json").write_text(json.dumps(
        {name: round(s, 2) for name, s in _run_times.items()}, indent=1) + "\n")
    plugins = request.config.pluginmanager
    reporter, capture = plugins.get_plugin("terminalreporter"), plugins.get_plugin("capturemanager")
    if reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():  # shown with or without -s
            reporter.write_line("")
            for name, seconds in _run_times.items():
                reporter.write_line(f"examples/{name}: {seconds:.1f} s")


def _outputs(nb) -> list[dict]:
    return [output for cell in nb.cells if cell.cell_type == "code" for output in cell.outputs]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_draws_its_figures(path, kernel_specs, project_fmus):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code), \
        f"{path.name}: commit it cleared (no outputs)"
    assert nb.metadata["kernelspec"]["language"] == "python"
    nb.cells.insert(0, nbformat.v4.new_code_cell("import sys\nprint(sys.executable)"))

    # IPC sockets (no TCP port, no plain-text transport warning) in a short folder: a socket's
    # path has at most 107 bytes
    sockets = Path(tempfile.mkdtemp(prefix="qc-kernel-"))
    manager = KernelManager(kernel_name=KERNEL, kernel_spec_manager=kernel_specs,
                            transport="ipc", ip=str(sockets / "k"))
    client = NotebookClient(nb, km=manager, timeout=CELL_TIMEOUT_S, allow_errors=True,
                            resources={"metadata": {"path": str(EXAMPLES)}})
    start = time.perf_counter()
    try:
        client.execute()
    finally:
        if manager.has_kernel:
            manager.shutdown_kernel(now=True)
        shutil.rmtree(sockets, ignore_errors=True)
    seconds = time.perf_counter() - start
    _run_times[path.name] = seconds
    EXECUTED.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, EXECUTED / path.name)

    assert nb.cells[0].outputs[0]["text"].strip() == sys.executable
    errors = [f"{o['ename']}: {o['evalue']}" for o in _outputs(nb) if o.output_type == "error"]
    assert errors == [], f"{path.name}: {errors}"
    stderr = [o["text"] for o in _outputs(nb)
              if o.output_type == "stream" and o.name == "stderr"]
    assert stderr == [], f"{path.name} wrote to stderr: {stderr}"
    images = [o for o in _outputs(nb) if "image/png" in o.get("data", {})]
    assert images, f"{path.name} drew no figure"
    blank = [c.source.splitlines()[0] for c in nb.cells if c.cell_type == "code"
             and DRAWS.search(c.source)
             and not any("image/png" in o.get("data", {}) for o in c.outputs)]
    assert blank == [], f"{path.name}: cells that draw but show no figure"
    assert seconds < NOTEBOOK_BUDGET_S, f"{path.name} took {seconds:.0f} s"


def test_the_api_leaves_the_callers_matplotlib_backend_alone(tmp_path, project_fmus):
    """The figure writers behind ``plots=True`` draw on Figures of their own Agg canvases and
    never switch the backend, so a notebook's inline figures (here: the svg backend, as a
    stand-in that needs no kernel) keep being shown after the call. The report and the sweep
    are checked in the notebooks (04, 03): cells after them draw figures; every writer in
    tests/core/test_figures_backend.py."""
    code = f"""
import matplotlib
matplotlib.use("svg")
import matplotlib.pyplot as plt
import quadcosim
scenario = quadcosim.load_scenario("paper", stop_time=1.0)
result = quadcosim.simulate(scenario, out={str(tmp_path / "run")!r}, plots=True)
assert "fig3_positions.png" in result.files, result.files
print(matplotlib.get_backend())
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["svg"]
