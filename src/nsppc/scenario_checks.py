"""Checks of a scenario before its run: every set point reachable inside the joint limits, a fixed ρ0 that fits.

Moved out of :mod:`nsppc.experiment` (which calls them from ``build_scenario``) to keep it under the layout's
400 lines.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nsppc.config import ExperimentConfig
from nsppc.control.reference import Plan
from nsppc.errors import ConfigError, FunnelError, JointLimitError, RobotModelError
from nsppc.model.robot import Robot

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

__all__ = ["check_reachable", "check_rho0"]


def check_reachable(config: ExperimentConfig, robot: Robot, plan: Plan, q0: FloatArray) -> None:
    """Solve the IK of every set point in turn, inside the joint limits: an unreachable one is an error before the run.

    So is one that the IK reaches only beyond a joint limit (:func:`nsppc.model.ik.solve_ik`): the message names the
    set point, the joint and the limit.
    """
    q = q0
    restarts = plan.restarts
    hold_time = config.reference.hold_time
    for i, point in enumerate(config.reference.points):
        rotation = None
        if robot.task == "pose":
            rotation = plan.sample(restarts[i] + config.reference.move_time + 0.5 * hold_time).rotation
        try:
            q = robot.solve_ik(point, q, rotation)
        except JointLimitError as error:
            raise ConfigError(
                f"reference.setpoints[{i}]: {list(point)} is reachable by {robot.name} only beyond a joint limit "
                f"(from the previous set point's configuration): {error}"
            ) from None
        except RobotModelError:
            raise ConfigError(
                f"reference.setpoints[{i}]: {list(point)} is out of reach of {robot.name} "
                f"(no configuration found from the previous set point's)"
            ) from None


def check_rho0(config: ExperimentConfig, robot: Robot, plan: Plan, q0: FloatArray) -> None:
    """A fixed ρ0 must exceed the error at each restart, or the controller could not start its funnel there.

    The first restart uses the actual start error; later ones the jump of the desired position, assuming the
    previous set point was reached (with ``profile: minjerk`` it is zero).
    """
    if config.funnel.rho0 is None:
        return
    from nsppc.control.task import task_error

    funnel = config.funnel.for_task(robot.task_dim, config.orientation_rho_inf)
    for i, restart in enumerate(plan.restarts):
        if i == 0:
            e0 = task_error(robot.terms(q0, np.zeros(robot.nv)), plan.sample(restart)).e
        else:
            e0 = np.zeros(robot.task_dim)
            jump = plan.sample(restart - 1e-6).position - plan.sample(restart).position
            e0[: len(jump)] = jump
        try:
            funnel.start(restart, e0)
        except FunnelError:
            raise ConfigError(
                f"funnel.rho0: {config.funnel.rho0} is too small for the error at the start of set point {i}, "
                f"|e| = {np.abs(e0).round(6).tolist()} (leave rho0 unset to choose it from the error there)"
            ) from None
