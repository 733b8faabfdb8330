"""Whether an arm can move its end effector along every row of its task: the rank of ``J`` over the postures of a run.

A task the arm cannot span (a planar arm given the ``xyz`` task: nothing moves it along z) runs with
``σ_min(J) = 0`` on every step, so the funnel of the row that cannot move is met or missed by luck.
:func:`check_task_span` finds it before a run: it stacks ``J`` at the start posture and, if that one is rank
deficient (a singular start is allowed), at the inverse kinematics of each set point, and names the task rows
that none of these postures can move.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from nsppc.errors import RobotModelError
from nsppc.model.terms import FloatArray

if TYPE_CHECKING:
    from nsppc.model.robot import Robot

__all__ = ["ROW_NAMES", "check_task_span", "task_span"]

#: The names of each task's rows, in the order of ``J``'s rows: positions [m], then rotations about x, y, z [rad].
ROW_NAMES: dict[str, tuple[str, ...]] = {
    "xy": ("x", "y"),
    "xyz": ("x", "y", "z"),
    "pose": ("x", "y", "z", "rot_x", "rot_y", "rot_z"),
}

#: Singular values of the stacked ``J`` below this fraction of the largest count as zero [-].
RANK_TOLERANCE = 1e-9


def task_span(robot: Robot, postures: Sequence[FloatArray]) -> tuple[int, FloatArray]:
    """The rank of ``[J(q₁) … J(q_k)]`` and the task directions that no posture moves.

    Args:
        robot: The robot and its task (``m`` rows).
        postures: Configurations ``(nq,)`` [rad or m].

    Returns:
        ``(rank, directions)``: the rank (<= m) and an orthonormal basis ``(m, m − rank)`` of the directions
        ``u`` with ``uᵀ J(q) = 0`` at every posture (world frame).
    """
    stacked = np.hstack([robot.task_jacobian(q) for q in postures])
    u, s, _ = np.linalg.svd(stacked)
    rank = int(np.sum(s > RANK_TOLERANCE * max(float(s[0]), 1e-300))) if s.size else 0
    return rank, np.array(u[:, rank:])


def check_task_span(robot: Robot, q0: FloatArray, points: Sequence[Sequence[float]]) -> None:
    """Raise unless the task's rows can all move at the start posture or at the set points.

    Args:
        robot: The robot and its task.
        q0: The start configuration ``(nq,)`` [rad or m].
        points: The set points (task positions [m]); their IK (from the previous one's, skipping any that fail)
            is tried only when ``J(q0)`` is rank deficient.

    Raises:
        RobotModelError: ``J`` stacked over ``q0`` and the set points' postures has rank below the task's
            dimension; the message names the rows that cannot move and the rank.
    """
    m = robot.task_dim
    rank, directions = task_span(robot, [q0])
    if rank == m:
        return
    postures, q = [q0], q0
    for point in points:
        try:
            q = robot.solve_ik(point, q)
        except RobotModelError:
            continue
        postures.append(q)
    rank, directions = task_span(robot, postures)
    if rank == m:
        return
    names = ROW_NAMES[robot.task]
    rows = [names[i] for i in range(m) if float(np.linalg.norm(directions[i])) > 0.5]
    shown = "; ".join(str(np.round(d, 3).tolist()) for d in directions.T)
    raise RobotModelError(
        f"task {robot.task!r} cannot be spanned by {robot.name}: J has rank {rank} < {m} at the start posture and "
        f"the set points ({len(postures)} postures), so task row(s) {', '.join(rows) or '?'} cannot move "
        f"(direction {shown} in the world frame); choose a task the arm spans"
    )
