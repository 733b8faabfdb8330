"""The actuators' torque limits: checking them, and saturating a commanded torque to them.

A commanded torque is clipped entry by entry to ``±limit`` [N m]; a joint without a limit has ``inf``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from nsppc.control.linalg import kernel
from nsppc.errors import SimulationError

if TYPE_CHECKING:
    from nsppc.model.robot import Robot

__all__ = ["TorqueLimitsSpec", "check_torque_limits", "saturate", "saturate_kernel"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
#: What a simulator accepts as torque limits: none, the URDF's effort limits, or one limit per joint [N m].
TorqueLimitsSpec = Literal["urdf"] | FloatArray | Sequence[float] | None


@kernel
def saturate_kernel(tau: FloatArray, limits: FloatArray, out: FloatArray) -> int:
    """Clip ``tau`` [N m] to ``±limits`` into ``out``: −1 if ``tau`` is not finite, 1 if an entry was clipped, else 0.

    ``limits`` has ``inf`` for a joint without a limit; on −1, ``out`` is incomplete.
    """
    clipped = 0
    for i in range(tau.shape[0]):
        value = tau[i]
        if not math.isfinite(value):
            return -1
        if value > limits[i]:
            value, clipped = limits[i], 1
        elif value < -limits[i]:
            value, clipped = -limits[i], 1
        out[i] = value
    return clipped


def check_torque_limits(plant: Robot, torque_limits: TorqueLimitsSpec) -> tuple[FloatArray | None, str]:
    """Check torque limits against a plant.

    Args:
        plant: The simulated robot.
        torque_limits: ``None`` (no limits), ``"urdf"`` (the plant's effort limits) or one limit per joint [N m]
            (``inf`` for none).

    Returns:
        The limits ``(nv,)`` [N m] (``None`` for none) and their name for the log: ``"none"``, ``"urdf"`` or
        ``"custom"``.

    Raises:
        SimulationError: An unknown name, a wrong number of limits, or a limit that is not positive (NaN included;
            for ``"urdf"``, the message names the joints without a positive effort limit).
    """
    nv = int(plant.model.nv)
    if torque_limits is None:
        return None, "none"
    if isinstance(torque_limits, str):
        if torque_limits != "urdf":
            raise SimulationError(f"torque_limits must be None, 'urdf' or {nv} limits, got {torque_limits!r}")
        limits = plant.effort_limits
        bad = [name for name, limit in zip(plant.joint_names, limits, strict=True) if not limit > 0]
        if bad:
            raise SimulationError(
                f"torque_limits='urdf' but {plant.name}'s URDF gives no positive effort limit for "
                f"joints {', '.join(bad)} (limits {limits.tolist()})"
            )
        return limits, "urdf"
    try:
        limits = np.array(torque_limits, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(f"torque_limits must be None, 'urdf' or {nv} limits, got {torque_limits!r}") from None
    if limits.shape != (nv,):
        raise SimulationError(
            f"torque_limits must have {nv} entries (one per joint of {plant.name}) [N m], got shape {limits.shape}"
        )
    if not np.all(limits > 0):  # also rejects NaN
        raise SimulationError(f"torque_limits must be positive (inf for none) [N m], got {limits.tolist()}")
    return limits, "custom"


def saturate(tau: FloatArray, limits: FloatArray | None) -> tuple[FloatArray, bool]:
    """Clip a torque to the torque limits.

    Args:
        tau: Commanded torque ``(nv,)`` [N m].
        limits: The limits ``(nv,)`` [N m] (``inf``: none), or ``None`` for no limits.

    Returns:
        The applied torque (a new array; NaN stays NaN) and whether any entry was clipped.
    """
    if limits is None:
        return np.array(tau, dtype=float), False
    clipped = np.clip(tau, -limits, limits)
    return clipped, bool(np.any(clipped != tau))
