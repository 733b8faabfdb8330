"""The Pareto front of points to be minimized in both coordinates (peak hold error against peak torque)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["pareto_front"]


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point dominates, sorted by the first coordinate.

    A point dominates another when it is no larger in both coordinates and smaller in at least one. Of equal
    points the first is kept.

    Args:
        points: ``(x, y)`` pairs, both to be minimized (finite).

    Returns:
        The front's indices, by increasing ``x`` (so decreasing ``y``).
    """
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1], i))
    front: list[int] = []
    best_y = float("inf")
    for i in order:
        if points[i][1] < best_y:
            front.append(i)
            best_y = points[i][1]
    return front
