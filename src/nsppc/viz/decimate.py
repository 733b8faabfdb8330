"""Decimation of long series for drawing: a few points per pixel, every extreme kept.

A figure is about a thousand pixels wide; a 600 s run at 1 kHz has 600 000 steps. :func:`envelope_indices` cuts
the steps into equal buckets (about one per pixel) and keeps, in each, its first step and the steps at which
each series has its minimum and its maximum: the line drawn through the kept steps reaches every peak of the
full series, so a single step outside the funnel stays visible. Steps that must be drawn exactly (a funnel's
restart and the step before it, a hold's edges) are kept as given.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["bucket_size", "envelope_indices", "uniform_indices"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
IntArray = np.ndarray[Any, np.dtype[np.intp]]


def bucket_size(count: int, buckets: int) -> int:
    """Steps per bucket when ``count`` steps are cut into at most ``buckets`` buckets (at least 1)."""
    return max(1, math.ceil(count / max(1, buckets)))


def _with_kept(indices: Iterable[IntArray], count: int, keep: Iterable[int] | IntArray) -> IntArray:
    extra = np.asarray(list(keep) if not isinstance(keep, np.ndarray) else keep, dtype=np.intp).ravel()
    extra = extra[(extra >= 0) & (extra < count)]
    parts = [*indices, extra, np.array([0, count - 1], dtype=np.intp)]
    kept = np.unique(np.concatenate(parts)).astype(np.intp)
    return kept[kept < count]


def uniform_indices(count: int, points: int, keep: Iterable[int] | IntArray = ()) -> IntArray:
    """Every ``ceil(count / points)``-th step, the last step and the steps in ``keep``, sorted and unique.

    Args:
        count: Number of steps.
        points: About how many steps to keep (besides ``keep``).
        keep: Steps always kept (out-of-range ones are ignored).

    Returns:
        Indices into the steps, increasing; empty for ``count == 0``.
    """
    if count <= 0:
        return np.zeros(0, dtype=np.intp)
    return _with_kept([np.arange(0, count, bucket_size(count, points), dtype=np.intp)], count, keep)


def envelope_indices(series: FloatArray, buckets: int, keep: Iterable[int] | IntArray = ()) -> IntArray:
    """Steps that keep each series' minimum and maximum in each of ``buckets`` equal runs of steps.

    Args:
        series: ``(K,)`` or ``(K, n)``: one or ``n`` series over the same steps. NaN is ignored (a bucket that
            is NaN throughout keeps only its first step); ``±inf`` counts as an extreme.
        buckets: Number of buckets (about the pixels of the figure's width); each keeps its first step and
            the steps of each column's minimum and maximum, so at most ``1 + 2 n`` steps.
        keep: Steps always kept, e.g. a restart of the funnel and the step before it (out-of-range ones are
            ignored). The first and last steps are always kept.

    Returns:
        Indices into the steps, increasing and unique; empty for ``K == 0``. Drawn through these steps, each
        series has the same minimum and maximum as over all steps, in every bucket.
    """
    values = np.asarray(series, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    count = values.shape[0]
    if count == 0:
        return np.zeros(0, dtype=np.intp)
    size = bucket_size(count, buckets)
    rows = math.ceil(count / size)
    padded = np.full((rows * size, values.shape[1]), np.nan)
    padded[:count] = values
    blocks = padded.reshape(rows, size, values.shape[1])
    nan = np.isnan(blocks)
    low = np.argmin(np.where(nan, np.inf, blocks), axis=1)  # (rows, n): NaN never wins, an all-NaN bucket gives 0
    high = np.argmax(np.where(nan, -np.inf, blocks), axis=1)
    base = (np.arange(rows, dtype=np.intp) * size)[:, None]
    found = [base[:, 0], (base + low).ravel(), (base + high).ravel()]
    return _with_kept(found, count, keep)
