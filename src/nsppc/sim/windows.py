"""Time profiles of disturbances: one window, or several, with optional smooth ramps.

A profile gives a scale in ``[0, 1]`` at each time: :class:`Window` (one interval) or :class:`Windows` (several,
for example "during the holds"). Each also tells the span around a time on which its scale is steady
(``steady_span``), so that a simulation can keep a disturbance's value between the edges instead of evaluating it
at every physics stage.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from nsppc.errors import SimulationError

__all__ = ["Profile", "Window", "Windows", "check_time"]


def check_time(value: float, name: str, owner: str, allow_inf: bool = False) -> float:
    """``value`` as a float time [s], checked: a real number, finite (or ``+inf`` with ``allow_inf``).

    Raises:
        SimulationError: Not a number, NaN, or infinite where that is not allowed (the message names ``owner``).
    """
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise SimulationError(f"{owner}: {name} must be a number [s], got {value!r}")
    number = float(value)
    if math.isnan(number) or (math.isinf(number) and not (allow_inf and number > 0)):
        allowed = "finite or +inf" if allow_inf else "finite"
        raise SimulationError(f"{owner}: {name} must be {allowed} [s], got {number}")
    return number


def _rise(u: float) -> float:
    """Cosine ramp from 0 at ``u <= 0`` to 1 at ``u >= 1`` (C¹: zero slope at both ends)."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * u)


@dataclass(frozen=True)
class Window:
    """One time interval ``[start, stop)`` with optional smooth edges.

    The scale is 0 outside the interval and 1 inside; with ``ramp > 0`` it rises smoothly (a cosine ramp)
    over the ``ramp`` seconds after ``start`` and falls over the ``ramp`` seconds before ``stop``. If the
    interval is shorter than two ramps, the two edges meet and the scale peaks below 1.

    Attributes:
        start: Start of the interval [s] (finite).
        stop: End of the interval [s] (``inf``: never ends).
        ramp: Duration of each smooth edge [s] (0: a step).
    """

    start: float = 0.0
    stop: float = math.inf
    ramp: float = 0.0

    def __post_init__(self) -> None:
        """Check the times.

        Raises:
            SimulationError: A time is not a number, ``start`` or ``ramp`` is not finite, ``stop < start`` or
                ``ramp < 0``.
        """
        start = check_time(self.start, "start", "Window")
        stop = check_time(self.stop, "stop", "Window", allow_inf=True)
        ramp = check_time(self.ramp, "ramp", "Window")
        if stop < start:
            raise SimulationError(f"Window: stop ({stop} s) is before start ({start} s)")
        if ramp < 0:
            raise SimulationError(f"Window: ramp must be >= 0 [s], got {ramp}")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "stop", stop)
        object.__setattr__(self, "ramp", ramp)

    def scale(self, t: float) -> float:
        """The scale in ``[0, 1]`` at time ``t`` [s]."""
        if t < self.start or t >= self.stop:
            return 0.0
        ramp = self.ramp
        if ramp <= 0.0:
            return 1.0
        rise = _rise((t - self.start) / ramp)
        fall = 1.0 if math.isinf(self.stop) else _rise((self.stop - t) / ramp)
        return min(rise, fall)

    def steady_span(self, t: float) -> tuple[float, float]:
        """The interval ``[lo, hi)`` around ``t`` [s] on which the scale keeps its value at ``t``.

        Returns:
            ``(lo, hi)`` with ``lo <= t < hi``, or ``(t, t)`` on a ramp (the scale changes at once).
        """
        if t < self.start:
            return -math.inf, self.start
        if t >= self.stop:
            return self.stop, math.inf
        if self.ramp <= 0.0:
            return self.start, self.stop
        lo, hi = self.start + self.ramp, self.stop - self.ramp  # the plateau (empty if the edges meet)
        return (lo, hi) if lo <= t < hi else (t, t)


@dataclass(frozen=True)
class Windows:
    """Several time intervals sharing one ramp; the scale is the largest of the intervals' scales.

    Attributes:
        intervals: ``(start, stop)`` pairs [s], each as for :class:`Window`.
        ramp: Duration of each smooth edge [s].
    """

    intervals: tuple[tuple[float, float], ...]
    ramp: float = 0.0

    def __post_init__(self) -> None:
        """Check every interval and turn the intervals into a tuple of pairs of floats.

        Raises:
            SimulationError: An interval is not a pair, or is not valid as a :class:`Window`.
        """
        pairs: list[tuple[float, float]] = []
        windows: list[Window] = []
        try:
            items = list(self.intervals)
        except TypeError:
            raise SimulationError(f"Windows: intervals must be (start, stop) pairs, got {self.intervals!r}") from None
        for index, interval in enumerate(items):
            try:
                start, stop = interval
            except (TypeError, ValueError):
                raise SimulationError(
                    f"Windows: interval {index} must be a (start, stop) pair [s], got {interval!r}"
                ) from None
            try:
                window = Window(start, stop, self.ramp)
            except SimulationError as error:
                raise SimulationError(f"Windows: interval {index}: {error}") from None
            windows.append(window)
            pairs.append((window.start, window.stop))
        object.__setattr__(self, "intervals", tuple(pairs))
        object.__setattr__(self, "ramp", float(self.ramp))
        object.__setattr__(self, "_windows", tuple(windows))

    @property
    def windows(self) -> tuple[Window, ...]:
        """The intervals as :class:`Window` objects."""
        windows: tuple[Window, ...] = self.__dict__["_windows"]
        return windows

    def scale(self, t: float) -> float:
        """The scale in ``[0, 1]`` at time ``t`` [s] (0 if there are no intervals)."""
        best = 0.0
        for index, (start, stop) in enumerate(self.intervals):  # asked at every physics stage: test t first
            if start <= t < stop:
                if self.ramp <= 0.0:
                    return 1.0
                best = max(best, self.windows[index].scale(t))
        return best

    def steady_span(self, t: float) -> tuple[float, float]:
        """The interval ``[lo, hi)`` around ``t`` [s] on which the scale keeps its value at ``t``.

        The scale is the largest of the intervals' scales, so it is steady where all of them are.

        Returns:
            ``(lo, hi)`` with ``lo <= t < hi``, or ``(t, t)`` on a ramp.
        """
        lo, hi = -math.inf, math.inf
        for window in self.windows:
            start, stop = window.steady_span(t)
            lo, hi = max(lo, start), min(hi, stop)
        return (lo, hi) if lo <= t < hi else (t, t)


Profile = Window | Windows
