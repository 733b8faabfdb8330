"""The error of the replay modules (:mod:`nsppc.viz.replay` and the modules it is built from)."""

from __future__ import annotations

from nsppc.errors import NsppcError

__all__ = ["ReplayError"]


class ReplayError(NsppcError):
    """A replay cannot be made: bad arguments, or the meshcat server or the browser failed.

    Bad arguments are a log that does not fit the robot, an unknown link, a bad frame rate or set points.
    """
