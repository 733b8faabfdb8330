"""How the benchmarks' Markdown tables write a value: one rule for every table of :mod:`nsppc.bench`."""

from __future__ import annotations

from typing import Any

__all__ = ["cell"]


def cell(value: Any, scale: float = 1.0, digits: int = 3) -> str:
    """``value`` as a table cell.

    ``–`` for none, ``yes``/``no`` for a flag, an integer as it is, else ``value · scale`` with ``digits`` decimals
    (``scale`` 1e3 turns [m] into [mm]).
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value * scale:.{digits}f}"
