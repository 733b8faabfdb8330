"""The end-effector tasks a robot can be given: their names and their rows of the frame's Jacobian."""

from __future__ import annotations

from typing import Literal, cast, get_args

from nsppc.errors import RobotModelError, list_choices

__all__ = ["TASKS", "TASK_ROWS", "TaskName", "as_task"]

TaskName = Literal["xy", "xyz", "pose"]
"""``"xy"`` (planar position [m]), ``"xyz"`` (3-D position [m]) or ``"pose"`` (position [m] and orientation [rad])."""

TASKS: tuple[str, ...] = get_args(TaskName)
"""The task names, in order of dimension."""

#: The task's rows of the frame's 6 × nv Jacobian (linear rows first): always the first ``task_dim`` rows.
TASK_ROWS: dict[str, tuple[int, ...]] = {"xy": (0, 1), "xyz": (0, 1, 2), "pose": (0, 1, 2, 3, 4, 5)}


def as_task(task: str) -> TaskName:
    """Check a task name and return it typed.

    Raises:
        RobotModelError: The name is not one of ``"xy"``, ``"xyz"``, ``"pose"``.
    """
    if task not in TASKS:
        raise RobotModelError(f"unknown task {task!r}; choose one of {list_choices(TASKS)}")
    return cast(TaskName, task)
