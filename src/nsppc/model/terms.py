"""The dynamics and task terms of one state, as handed out by :meth:`nsppc.model.robot.Robot.terms`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["FloatArray", "PinocchioTerms", "Terms"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

#: ``(M, C, g, J6, J6dot, placement)`` of :meth:`nsppc.model.robot.Robot.pinocchio_terms`.
PinocchioTerms = tuple[Any, Any, Any, Any, Any, Any]


@dataclass(frozen=True, eq=False)
class Terms:
    """The dynamics and task terms of one state ``(q, v)``, all computed from the same state.

    The dynamics follow the paper's convention ``M q̈ + C q̇ + g + τ_d = τ`` (eq. 1).

    Attributes:
        q: Joint configuration, shape ``(nq,)`` [rad or m].
        v: Joint velocity, shape ``(nv,)`` [rad/s or m/s].
        M: Joint-space inertia matrix, symmetric positive definite, ``(nv, nv)`` [kg m²].
        Minv: Inverse of ``M``, ``(nv, nv)``.
        C: Coriolis matrix with ``Ṁ = C + Cᵀ`` and ``C v`` the Coriolis and centrifugal torque, ``(nv, nv)``.
        g: Gravity torque, ``(nv,)`` [N m].
        J: Task Jacobian, the world-aligned rows of the task (linear rows, then angular for ``"pose"``),
            ``(m, nv)``.
        Jdot: Time derivative of ``J`` along ``v``, ``(m, nv)``.
        Jdot_v: ``J̇ q̇``, the task acceleration at zero joint acceleration, ``(m,)``.
        x: Task position: the end-effector position's task rows (``xy``: 2, ``xyz`` and ``pose``: 3) [m].
        xdot: Task velocity ``J v`` (``pose``: linear then angular velocity, world-aligned), ``(m,)``.
        position: End-effector position in the world frame, ``(3,)`` [m].
        rotation: End-effector orientation in the world frame, ``(3, 3)``.
    """

    q: FloatArray
    v: FloatArray
    M: FloatArray
    Minv: FloatArray
    C: FloatArray
    g: FloatArray
    J: FloatArray
    Jdot: FloatArray
    Jdot_v: FloatArray
    x: FloatArray
    xdot: FloatArray
    position: FloatArray
    rotation: FloatArray
