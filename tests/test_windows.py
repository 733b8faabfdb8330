"""The time checks of the profiles, and the steady spans of several intervals together."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsppc.errors import SimulationError
from nsppc.sim.windows import Window, Windows, check_time


def test_check_time() -> None:
    assert check_time(1, "start", "Window") == 1.0 and isinstance(check_time(1, "start", "Window"), float)
    assert check_time(math.inf, "stop", "Window", allow_inf=True) == math.inf
    for value, match in ((True, "must be a number"), ("1", "must be a number"), (math.nan, "must be finite"),
                         (math.inf, "must be finite"), (-math.inf, "must be finite")):  # fmt: skip
        with pytest.raises(SimulationError, match=rf"Owner: start {match}"):
            check_time(value, "start", "Owner")  # type: ignore[arg-type]
    with pytest.raises(SimulationError, match=r"stop must be finite or \+inf"):
        check_time(-math.inf, "stop", "Owner", allow_inf=True)


def test_the_steady_span_of_windows_is_that_of_all_their_intervals() -> None:
    windows = Windows(((0.0, 1.0), (0.5, 2.0), (3.0, 4.0)))
    assert windows.steady_span(0.2) == (0.0, 0.5)
    assert windows.steady_span(1.5) == (1.0, 2.0)
    assert windows.steady_span(2.5) == (2.0, 3.0)
    assert windows.steady_span(10.0) == (4.0, math.inf)
    ramped = Window(1.0, 3.0, ramp=0.5)
    assert ramped.steady_span(1.2) == (1.2, 1.2)  # on a ramp
    assert ramped.steady_span(2.0) == (1.5, 2.5)
    for t in np.linspace(1.5, 2.5, 11)[:-1]:
        assert ramped.scale(float(t)) == 1.0
