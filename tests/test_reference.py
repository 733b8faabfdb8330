"""Set-point plans: the sample at rest is built once and reused, and equals the sample computed afresh."""

from __future__ import annotations

import numpy as np
import pytest

from nsppc import Setpoints
from nsppc.control.reference import SetpointPlan


def fresh_sample(plan: SetpointPlan, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    other = plan.spec.plan(plan.t0, plan._starts[0], None)  # a new plan: nothing cached
    sample = other.sample(t)
    return sample.position, sample.velocity, sample.acceleration


@pytest.mark.parametrize("profile", ["step", "minjerk"])
def test_a_cached_sample_at_rest_equals_a_fresh_one(profile: str) -> None:
    spec = Setpoints(np.array([[0.1, 0.2], [0.3, -0.1], [0.0, 0.0]]), move_time=0.5, hold_time=0.25, profile=profile)
    plan = spec.plan(1.0, np.array([0.0, 0.1]), None)
    edges = [r + d for r in plan.restarts for d in (0.0, spec.move_time)]
    times = sorted({*np.linspace(0.5, 4.0, 701), *[e + s for e in edges for s in (-1e-9, -1e-12, 0.0, 1e-12, 1e-9)]})
    for t in times:  # in order, so that the plan's cache is used and moved along
        sample = plan.sample(float(t))
        for got, expected in zip(
            (sample.position, sample.velocity, sample.acceleration), fresh_sample(plan, t), strict=True
        ):
            np.testing.assert_array_equal(got, expected, err_msg=f"t={t!r}")
