"""The paper's figures of a run (Figs. 2–4, plus inputs and disturbances) as PNG files.

The figures that are written to files are standalone :class:`matplotlib.figure.Figure`
objects on an Agg canvas (:func:`new_figure`): no pyplot, no backend selected, nothing left
in the caller's matplotlib state, so that a notebook's ``%matplotlib inline`` (or a script's
interactive backend) stays as it was. :meth:`quadcosim.Result.plot` asks for pyplot
figures instead, made in whatever backend the caller uses, so that a notebook shows them.

The figures are drawn after the run from a decimated copy of the recorded rows kept while it
runs (:class:`RunFigures`): at most :data:`MAX_POINTS` points per curve (every m-th row, m
the smallest that fits), so that memory and drawing time do not grow with the run's length.
A 40 s run recorded at 1 ms (40 001 rows) is drawn from every 3rd row — 13 334 points per
curve, some 15 per pixel of the 880-pixel-wide axes — which looks the same as all of them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadcosim import signals
from quadcosim.figures import save_figure
from quadcosim.models.metrics import reference_positions
from quadcosim.orchestrator.observers import Decimator

#: Largest number of points per curve in a run's figures.
MAX_POINTS = 20_000
DISTURBANCES = ("dist_tau_phi", "dist_tau_theta", "dist_tau_psi", "dist_fx", "dist_fy",
                "dist_fz")


class RunFigures(Decimator):
    """Keeps a decimated copy of the columns the figures use; draws them after a complete run.

    Parameters
    ----------
    out_dir : Path
        Folder of the PNG files.
    trajectory : Trajectory or None
        The reference (None: the E-SSPC's held references are drawn).
    plant, mpc, hinf : str
        Instance names.
    """

    def __init__(self, out_dir: Path, trajectory=None, plant: str = "plant", mpc: str = "mpc",
                 hinf: str = "hinf"):
        names = ([f"{plant}.{a}" for a in ("x", "y", "z", "phi", "theta", "psi")]
                 + [f"{mpc}.{a}_ref" for a in ("x", "y", "z", "phi", "theta", "psi")]
                 + [f"{hinf}.{a}_d" for a in ("phi", "theta", "psi")] + [f"{mpc}.U1"]
                 + [f"{hinf}.tau_{a}" for a in ("phi", "theta", "psi")]
                 + [f"{plant}.{d}" for d in DISTURBANCES])
        super().__init__(names, max_points=MAX_POINTS)
        self.out_dir, self.trajectory = Path(out_dir), trajectory
        self.instances = {"plant": plant, "mpc": mpc, "hinf": hinf}
        self.files: list[str] = []

    def finished(self, execution, complete: bool) -> None:
        super().finished(execution, complete)
        if complete and not signals.pending():  # interrupted after the last step: no figures
            self.files = plot_results(self.out_dir, self.time, self.columns, self.trajectory,
                                      **self.instances)

    def contribute(self, summary: dict) -> None:
        summary.setdefault("files", []).extend(self.files)


def plot_results(out_dir: Path, time: np.ndarray, columns: dict[str, np.ndarray],
                 trajectory=None, plant: str = "plant", mpc: str = "mpc",
                 hinf: str = "hinf") -> list[str]:
    """The paper's Figs. 2–4 plus control inputs and disturbances, as PNG files.

    Parameters
    ----------
    out_dir : Path
        Folder of the PNG files.
    time, columns : arrays
        The results table (s; ``instance.variable`` columns).
    trajectory : Trajectory, optional
        The reference, evaluated at ``time`` for the reference curves; without it the
        E-SSPC's held references ``mpc.x_ref`` … are drawn.
    plant, mpc, hinf : str
        Instance names.

    Returns
    -------
    list of str
        Names of the files written (a figure whose columns are missing is skipped).
    """
    figures = paper_figures(time, columns, trajectory, plant, mpc, hinf)
    return [save_figure(fig, out_dir / f"{name}.png") for name, fig in figures.items()]


def new_figure(figsize: tuple[float, float], *, pyplot: bool = False):
    """An empty matplotlib figure, drawn by Agg unless ``pyplot`` asks for the caller's
    backend.

    Parameters
    ----------
    figsize : tuple of float
        Width and height (inches).
    pyplot : bool
        False: a standalone :class:`matplotlib.figure.Figure` on a ``FigureCanvasAgg``,
        for a file (``savefig``); pyplot is not involved, no backend is selected and the
        figure is freed with its last reference. True: ``matplotlib.pyplot.figure``, in the
        backend the caller has (shown inline in a notebook, by ``plt.show()`` in a script).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if pyplot:
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def new_subplots(*grid: int, figsize: tuple[float, float], pyplot: bool = False, **options):
    """A figure of :func:`new_figure` and its grid of axes, as ``matplotlib.pyplot.subplots``.

    Parameters
    ----------
    *grid : int
        Rows and columns (default one axes).
    figsize : tuple of float
        Width and height (inches).
    pyplot : bool
        As for :func:`new_figure`.
    **options
        ``sharex``, ``squeeze``, ``gridspec_kw`` … of ``Figure.subplots``.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : matplotlib.axes.Axes or array of Axes
    """
    fig = new_figure(figsize, pyplot=pyplot)
    return fig, fig.subplots(*grid, **options)


def paper_figures(time: np.ndarray, columns: dict[str, np.ndarray], trajectory=None,
                  plant: str = "plant", mpc: str = "mpc", hinf: str = "hinf", *,
                  pyplot: bool = False) -> dict:
    """The figures of :func:`plot_results` as matplotlib Figures, by file stem.

    Parameters
    ----------
    time, columns : arrays
        The results table (s; ``instance.variable`` columns).
    trajectory : Trajectory, optional
        The reference (see :func:`plot_results`).
    plant, mpc, hinf : str
        Instance names.
    pyplot : bool
        Make them with pyplot, in the caller's backend (:func:`new_figure`); default
        standalone Agg figures.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``fig2_path_3d``, ``fig3_positions``, ``fig4_attitudes``,
        ``fig5_inputs_disturbances``: those whose columns the table has.
    """
    def col(instance: str, name: str):
        return columns.get(f"{instance}.{name}")

    figures = {}
    position = [col(plant, a) for a in "xyz"]
    if any(p is None for p in position):
        return figures
    if trajectory is not None:
        ref = reference_positions(trajectory, time)
        reference = [ref[:, i] for i in range(3)]
        ref_label = "reference"
    else:
        reference = [col(mpc, f"{a}_ref") for a in "xyz"]
        ref_label = "E-SSPC reference (held)"

    fig = new_figure((7, 6), pyplot=pyplot)
    ax = fig.add_subplot(projection="3d")
    if reference[0] is not None:
        ax.plot(*reference, "--", color="tab:red", lw=1.2, label=ref_label)
    ax.plot(*position, color="tab:blue", lw=1.0, label="quadrotor")
    ax.scatter(*(p[:1] for p in position), color="k", s=12, label="start")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title("Path in 3-D (paper Fig. 2)")
    ax.legend(loc="upper left")
    figures["fig2_path_3d"] = fig

    fig, axes = new_subplots(3, 1, figsize=(8, 7), sharex=True, pyplot=pyplot)
    for ax, axis, actual, ref in zip(axes, "xyz", position, reference):
        if ref is not None:
            ax.plot(time, ref, "--", color="tab:red", lw=1.2, label=ref_label)
        ax.plot(time, actual, color="tab:blue", lw=1.0, label=axis)
        ax.set_ylabel(f"{axis} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("Positions and references (paper Fig. 3)")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    figures["fig3_positions"] = fig

    angles = [col(plant, a) for a in ("phi", "theta", "psi")]
    if all(a is not None for a in angles):
        fig, axes = new_subplots(3, 1, figsize=(8, 7), sharex=True, pyplot=pyplot)
        for ax, name, actual in zip(axes, ("phi", "theta", "psi"), angles):
            filtered, held = col(hinf, f"{name}_d"), col(mpc, f"{name}_ref")
            if held is not None:
                ax.plot(time, held, color="tab:gray", lw=0.8, label=f"{name}_ref (E-SSPC, held)")
            if filtered is not None:
                ax.plot(time, filtered, "--", color="tab:red", lw=1.2,
                        label=f"{name}_d (H-inf filtered)")
            ax.plot(time, actual, color="tab:blue", lw=1.0, label=name)
            ax.set_ylabel(f"{name} (rad)")
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=7)
        axes[0].set_title("Attitudes and references (paper Fig. 4)")
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        figures["fig4_attitudes"] = fig

    thrust = col(mpc, "U1")
    torques = {name: col(hinf, name) for name in ("tau_phi", "tau_theta", "tau_psi")}
    disturbances = {name: col(plant, name) for name in DISTURBANCES}
    if thrust is not None or any(v is not None for v in torques.values()):
        fig, axes = new_subplots(3, 1, figsize=(8, 7), sharex=True, pyplot=pyplot)
        if thrust is not None:
            axes[0].plot(time, thrust, color="tab:blue", lw=1.0)
        axes[0].set_ylabel("U1 (N)")
        axes[0].set_title("Control inputs and disturbances")
        for name, values in torques.items():
            if values is not None:
                axes[1].plot(time, values, lw=1.0, label=name)
        axes[1].set_ylabel("torque (N·m)")
        if axes[1].get_legend_handles_labels()[0]:
            axes[1].legend(loc="best", fontsize=8)
        for name, values in disturbances.items():
            if values is not None and np.any(values):
                unit = "N" if name.startswith("dist_f") else "N·m"
                axes[2].step(time, values, where="post", lw=1.2, label=f"{name} ({unit})")
        axes[2].set_ylabel("disturbance")
        if axes[2].get_legend_handles_labels()[0]:  # no disturbance: no legend (no warning)
            axes[2].legend(loc="best", fontsize=8)
        axes[-1].set_xlabel("time (s)")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        figures["fig5_inputs_disturbances"] = fig
    return figures


__all__ = ["MAX_POINTS", "RunFigures", "new_figure", "new_subplots", "paper_figures",
           "plot_results"]
