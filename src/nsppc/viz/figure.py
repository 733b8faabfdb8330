"""The figure frame every plot of :mod:`nsppc.viz.plots` is drawn in: fixed margins, PNG rendering, atomic writes.

A figure is a :class:`matplotlib.figure.Figure` with the Agg canvas (no ``pyplot``, no global state); its axes
have fixed margins [in] so that no layout engine has to draw it twice.
"""

from __future__ import annotations

import io
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from nsppc.atomic import atomic_write_bytes

__all__ = ["empty_note", "figure", "save"]

_DPI = 110
#: Figure margins and gaps between axes [in]: room for tick labels, axis labels and titles.
_MARGIN_LEFT, _MARGIN_RIGHT, _MARGIN_BOTTOM, _MARGIN_TOP, _MARGIN_TOP_TITLE = 0.95, 0.2, 0.55, 0.3, 0.6
_GAP_H, _GAP_W = 0.5, 0.75


def save(fig: Figure, path: Path) -> Path:
    """Render ``fig`` to PNG in memory and write it atomically."""
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_DPI)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def empty_note(ax: Axes, text: str = "no logged steps") -> None:
    """Write ``text`` in the middle of ``ax`` (an empty panel)."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


def figure(rows: int, cols: int, width: float, height: float, title: str) -> tuple[Figure, list[list[Axes]]]:
    """A figure of ``rows`` x ``cols`` axes with fixed margins [in] (a layout engine would draw it twice)."""
    fig = Figure(figsize=(width, height))
    top = _MARGIN_TOP_TITLE if title else _MARGIN_TOP
    axes_h = (height - top - _MARGIN_BOTTOM - (rows - 1) * _GAP_H) / rows
    axes_w = (width - _MARGIN_LEFT - _MARGIN_RIGHT - (cols - 1) * _GAP_W) / cols
    fig.subplots_adjust(
        left=_MARGIN_LEFT / width,
        right=1.0 - _MARGIN_RIGHT / width,
        bottom=_MARGIN_BOTTOM / height,
        top=1.0 - top / height,
        hspace=_GAP_H / max(axes_h, 0.1),
        wspace=_GAP_W / max(axes_w, 0.1),
    )
    grid = fig.subplots(rows, cols, squeeze=False)
    axes = [[grid[i][j] for j in range(cols)] for i in range(rows)]
    if title:
        fig.suptitle(title)
    return fig, axes
