"""``contact.png``: the normal contact force between each link and the obstacles over a run (MuJoCo engine).

Drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas and written atomically, as the other figures
(:mod:`nsppc.viz.plots`); the holds of the plan are shaded. The forces are those of
:func:`nsppc.sim.contacts.contact_record`.
"""

from __future__ import annotations

import io
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from nsppc.atomic import atomic_write_bytes
from nsppc.control.reference import Plan
from nsppc.sim.contacts import ContactRecord

__all__ = ["plot_contact"]

_DPI = 110
_HOLD_COLOR = "0.9"


def plot_contact(record: ContactRecord, plan: Plan | None, path: Path, title: str = "") -> Path:
    """Write ``contact.png``: one curve per link that touched an obstacle, normal force [N] over time [s].

    Args:
        record: The run's contact.
        plan: The set points' plan, whose holds are shaded (``None``: none).
        path: The PNG to write.
        title: The figure's title.

    Returns:
        ``path``.
    """
    fig = Figure(figsize=(8.0, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    t = record.t
    if plan is not None and len(t):
        for start, stop in plan.holds:
            if start <= t[-1]:
                ax.axvspan(start, min(stop, float(t[-1])), color=_HOLD_COLOR, zorder=0, linewidth=0)
    for i, link in enumerate(record.links):
        ax.plot(t, record.force[:, i], linewidth=1.0, label=link)
    if record.links:
        ax.legend(loc="upper right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no contact", transform=ax.transAxes, ha="center", va="center", color="0.4")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normal contact force [N]")
    ax.grid(True, linewidth=0.3)
    fig.suptitle(title or "contact with the obstacles (holds shaded)")
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.15, top=0.88)
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_DPI)
    atomic_write_bytes(path, buffer.getvalue())
    return path
