"""Inverse kinematics of the end-effector task: damped Newton iterations on the task error.

The orientation error of the pose task is Pinocchio's ``log3`` of ``R Rdᵀ`` (a world-frame rotation vector
[rad]), so this module needs nothing beyond the model layer.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from nsppc.errors import RobotModelError
from nsppc.model.terms import FloatArray

if TYPE_CHECKING:
    from nsppc.model.robot import Robot

__all__ = ["solve_ik"]

#: Damping of the Newton step's ``J Jᵀ`` [m², rad²]: keeps the step finite at a singular configuration.
_STEP_DAMPING = 1e-8


def solve_ik(
    robot: Robot,
    x: Sequence[float] | FloatArray,
    q_guess: Sequence[float] | FloatArray | None = None,
    rotation: FloatArray | None = None,
    tolerance: float = 1e-10,
    max_iterations: int = 200,
) -> FloatArray:
    """A configuration whose task position is ``x`` (see :meth:`nsppc.model.robot.Robot.solve_ik`).

    Args:
        robot: The robot and its task.
        x: Target task position (the task's position rows) [m].
        q_guess: Start of the iterations (default: neutral); the solution stays near it on redundant arms.
        rotation: For the pose task, the target orientation (default: the one at ``q_guess``).
        tolerance: Stop when the error norm is below this [m, rad].
        max_iterations: Give up after this many iterations.

    Returns:
        The configuration.

    Raises:
        RobotModelError: The target is not reached (for example out of the arm's reach).
    """
    q = robot.neutral() if q_guess is None else np.array(q_guess, dtype=float)
    target = np.asarray(x, dtype=float)
    k = robot.position_rows
    if target.shape != (k,):
        raise RobotModelError(f"IK target must have {k} entries for task {robot.task!r}, got {target.shape}")
    if robot.task == "pose" and rotation is None:
        rotation = robot.ee_pose(q)[1]
    error_norm = np.inf
    for _ in range(max_iterations):
        position, R = robot.ee_pose(q)
        error = position[:k] - target
        if rotation is not None:
            error = np.concatenate([error, pin.log3(R @ rotation.T)])
        error_norm = float(np.linalg.norm(error))
        if error_norm < tolerance:
            return q
        J = robot.task_jacobian(q)
        step = J.T @ np.linalg.solve(J @ J.T + _STEP_DAMPING * np.eye(len(error)), error)
        q = robot.integrate(q, -step)
    raise RobotModelError(
        f"IK did not reach x={target.tolist()} for {robot.name} (error {error_norm:.3g} after "
        f"{max_iterations} iterations): the target may be out of reach"
    )
