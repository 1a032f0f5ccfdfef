"""Figures as files: every PNG quadcosim writes goes through :func:`save_figure`."""

from __future__ import annotations

import io
import sys
from pathlib import Path

from .fileio import write_bytes_atomic

#: Resolution of every figure (dots per inch).
DPI = 110


def figure_png(fig, dpi: float = DPI) -> bytes:
    """A matplotlib figure encoded as PNG; the figure is closed.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : float
        Resolution (dots per inch), default :data:`DPI`.
    """
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    # quadcosim's own figures are on Agg canvases of their own (paper.figures.new_figure),
    # freed with their last reference; only a figure pyplot made is pyplot's to close, and
    # then pyplot is imported already: importing it here would only cost its import
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close(fig)
    return buffer.getvalue()


def save_figure(fig, path: Path) -> str:
    """Write a figure atomically as PNG, close it, and return the file name.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : Path
        The ``.png`` file.
    """
    write_bytes_atomic(path, figure_png(fig))
    return Path(path).name


__all__ = ["DPI", "figure_png", "save_figure"]
