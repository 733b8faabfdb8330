"""The checks of a run's inputs: initial state, start time and duration (:meth:`nsppc.sim.simulator.Simulator.run`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from nsppc.errors import SimulationError

__all__ = ["check_run_inputs"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


def check_run_inputs(
    name: str, nq: int, nv: int, q0: FloatArray, v0: FloatArray, t0: float, duration: object, dt: float
) -> tuple[FloatArray, FloatArray, int]:
    """Check a run's start and length.

    Args:
        name: The plant's name (for messages).
        nq: Its configuration size.
        nv: Its velocity size.
        q0: Initial configuration ``(nq,)``.
        v0: Initial velocity ``(nv,)``.
        t0: Initial time [s].
        duration: Simulated time [s].
        dt: Control period [s].

    Returns:
        Copies of ``q0`` and ``v0`` as float arrays, and the number of control steps ``round(duration / dt)``.

    Raises:
        SimulationError: A state of the wrong shape or not finite, a time that is not finite, or a duration that is
            not a finite number >= 0.
    """
    q = np.array(q0, dtype=float)
    v = np.array(v0, dtype=float)
    if q.shape != (nq,) or v.shape != (nv,):
        raise SimulationError(
            f"q0 must have shape ({nq},) and v0 shape ({nv},) for {name}, got {q.shape} and {v.shape}"
        )
    for label, value in (("q0", q), ("v0", v)):
        if not np.all(np.isfinite(value)):
            raise SimulationError(f"{label} must be finite, got {value.tolist()}")
    if not math.isfinite(t0):
        raise SimulationError(f"t0 must be finite [s], got {t0}")
    try:
        seconds = float(duration)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SimulationError(f"duration must be a number of seconds, got {duration!r}") from None
    if not (math.isfinite(seconds) and seconds >= 0):
        raise SimulationError(f"duration must be a finite number of seconds >= 0, got {seconds}")
    return q, v, round(seconds / dt)
