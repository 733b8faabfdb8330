"""Decimation for drawing: every bucket keeps its extremes, so a single step outside the funnel stays visible."""

from __future__ import annotations

import numpy as np
import pytest

from nsppc.viz.decimate import bucket_size, envelope_indices, uniform_indices


def test_decimation_keeps_the_min_and_max_of_each_bucket() -> None:
    rng = np.random.default_rng(0)
    K, buckets = 600_000, 1000
    series = np.column_stack([np.cumsum(rng.standard_normal(K)), rng.standard_normal(K)])
    series[123_457, 1] = 50.0  # one spike, as a single step outside a funnel
    series[400_001, 1] = -60.0
    idx = envelope_indices(series, buckets)
    assert len(idx) <= buckets * 5 + 2  # first, min and max of each column per bucket, and the ends
    assert np.all(np.diff(idx) > 0) and idx[0] == 0 and idx[-1] == K - 1
    assert {123_457, 400_001} <= set(idx.tolist())
    size = bucket_size(K, buckets)
    for b in (0, 123_457 // size, 999):
        block = slice(b * size, min(K, (b + 1) * size))
        kept = idx[(idx >= block.start) & (idx < block.stop)]
        for column in range(2):
            assert series[kept, column].max() == series[block, column].max()
            assert series[kept, column].min() == series[block, column].min()
    assert series[idx].max() == series.max() and series[idx].min() == series.min()


def test_a_violation_stays_visible_after_decimation() -> None:
    """One step above the upper bound among 100 000 inside: the decimated curve still crosses the bound there."""
    t = np.linspace(0.0, 100.0, 100_000)
    e = 0.004 * np.sin(t)
    upper = np.full_like(t, 0.01)
    e[71_234] = 0.0101
    margin = upper - e
    idx = envelope_indices(np.column_stack([e, margin]), 300)
    assert np.any(e[idx] > upper[idx])
    assert 71_234 in idx


def test_kept_steps_nan_and_edge_cases() -> None:
    series = np.arange(10.0)
    series[3:7] = np.nan
    idx = envelope_indices(series, 3, keep=[5, 42, -1])
    assert 5 in idx and 42 not in idx and -1 not in idx
    assert set(idx.tolist()) >= {0, 9}
    assert len(envelope_indices(np.zeros(0), 10)) == 0
    assert envelope_indices(np.full(7, np.nan), 2).tolist() == [0, 4, 6]  # all NaN: the first of each bucket
    np.testing.assert_array_equal(envelope_indices(np.array([1.0, np.inf, 0.0]), 1), [0, 1, 2])


@pytest.mark.parametrize(("count", "points"), [(0, 10), (1, 10), (10, 3), (1001, 100)])
def test_uniform_indices(count: int, points: int) -> None:
    idx = uniform_indices(count, points, keep=[count // 2])
    if count == 0:
        assert len(idx) == 0
        return
    assert idx[0] == 0 and idx[-1] == count - 1 and count // 2 in idx
    assert len(idx) <= points + 3
    assert np.all(np.diff(idx) > 0)
