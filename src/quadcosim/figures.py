"""Figures as files: every PNG quadcosim writes goes through :func:`save_figure`."""

from __future__ import annotations

import io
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
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plt.close(fig)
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
