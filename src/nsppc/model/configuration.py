"""A configuration given by a user: the model's ``nq`` numbers, or one angle per joint (``nv`` values).

An arm with continuous joints (example-robot-data's ``kinova``: ``nq`` 9, ``nv`` 6) holds each of them as
(cos θ, sin θ) in ``q``. Wherever a configuration is given (``robot.q0``, ``robot.q_guess``, a controller's
``posture``) one angle per joint is accepted too: it is mapped by Pinocchio's ``integrate`` from the neutral
configuration, which gives exactly (cos θ, sin θ) for a continuous joint and θ for the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from nsppc.errors import NsppcError
from nsppc.model.info import continuous_joints
from nsppc.model.terms import FloatArray

if TYPE_CHECKING:
    from nsppc.model.robot import Robot

__all__ = ["as_configuration"]


def as_configuration(
    robot: Robot, values: Sequence[float] | FloatArray, name: str, error: type[NsppcError]
) -> FloatArray:
    """``values`` as a configuration of ``robot``: its ``nq`` numbers, or one angle per joint (``nv``) [rad or m].

    Args:
        robot: The robot.
        values: ``nq`` numbers, or ``nv`` (a continuous joint's angle θ becomes its two numbers cos θ, sin θ).
        name: What the values are, for the message (for example ``"robot.q0"`` or ``"posture"``).
        error: The exception type to raise (the caller's: a config or a controller error).

    Returns:
        The configuration, a new float array of shape ``(nq,)``.

    Raises:
        NsppcError: Of type ``error``: another count (the message names the continuous joints, if any), or a
            value that is not finite, or a continuous joint's (cos, sin) pair whose norm is not 1 (to 1e-4).
    """
    array = np.array(values, dtype=float)
    if array.ndim == 1 and len(array) in (robot.nq, robot.nv):
        if not np.all(np.isfinite(array)):
            raise error(f"{name}: must be finite, got {array.tolist()}")
        if len(array) == robot.nq and robot.nq != robot.nv:
            _normalise_continuous(robot, array, name, error)
        return array if len(array) == robot.nq else robot.integrate(robot.neutral(), array)
    counts = f"{robot.nq} values" if robot.nq == robot.nv else f"{robot.nq} values or {robot.nv} (one per joint)"
    continuous = continuous_joints(robot.model)
    note = f"; continuous joints (two numbers each in q: cos, sin): {', '.join(continuous)}" if continuous else ""
    raise error(f"{name}: expected {counts} for {robot.name}, got {array.size}{note}")


def _normalise_continuous(robot: Robot, q: FloatArray, name: str, error: type[NsppcError]) -> None:
    """Check each continuous joint's (cos θ, sin θ) in ``q`` is a unit pair (to 1e-4) and make it exactly one."""
    model = robot.model
    for joint in continuous_joints(model):
        i = int(model.idx_qs[model.getJointId(joint)])
        norm = float(np.hypot(q[i], q[i + 1]))
        if abs(norm - 1.0) > 1e-4:
            raise error(
                f"{name}: joint {joint} is continuous, so q[{i}], q[{i + 1}] are its (cos θ, sin θ), whose norm must "
                f"be 1; got ({q[i]:g}, {q[i + 1]:g}), norm {norm:g} (or give one angle per joint, {robot.nv} values)"
            )
        q[i : i + 2] /= norm
