"""The checks of a run's inputs (nsppc.sim.run_inputs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsppc.errors import SimulationError
from nsppc.sim.run_inputs import check_run_inputs


def test_good_inputs_give_copies_and_the_step_count() -> None:
    q0, v0 = [0.1, 0.2], np.array([0.0, 1.0])
    q, v, steps = check_run_inputs("arm", 2, 2, q0, v0, 0.0, 0.0105, 1e-3)  # type: ignore[arg-type]
    assert steps == 10 and q.dtype == float and v is not v0 and np.array_equal(v, v0)


@pytest.mark.parametrize(
    ("q0", "v0", "t0", "duration", "message"),
    [
        ([0.0], [0.0, 0.0], 0.0, 1.0, r"q0 must have shape \(2,\) and v0 shape \(2,\) for arm, got \(1,\) and \(2,\)"),
        ([0.0, math.nan], [0.0, 0.0], 0.0, 1.0, r"q0 must be finite, got \[0.0, nan\]"),
        ([0.0, 0.0], [math.inf, 0.0], 0.0, 1.0, r"v0 must be finite"),
        ([0.0, 0.0], [0.0, 0.0], math.nan, 1.0, r"t0 must be finite \[s\], got nan"),
        ([0.0, 0.0], [0.0, 0.0], 0.0, "long", r"duration must be a number of seconds, got 'long'"),
        ([0.0, 0.0], [0.0, 0.0], 0.0, -1.0, r"duration must be a finite number of seconds >= 0, got -1.0"),
    ],
)
def test_bad_inputs_are_refused(q0: list, v0: list, t0: float, duration: object, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(SimulationError, match=message):
        check_run_inputs("arm", 2, 2, np.array(q0), np.array(v0), t0, duration, 1e-3)
