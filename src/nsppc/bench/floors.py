"""The two Pinocchio references a control step plus a physics step is timed against (``nsppc bench --speed``).

* :func:`floor_calls` (``floor_us``): a fixed set of Pinocchio calls that a step of this kind needs in some form:
  ``computeAllTerms``, the frame Jacobian, ``J̇q̇`` from the frame's classical acceleration, ``computeMinverse(q)``,
  ``aba`` and ``integrate``, all in Pinocchio's default convention. It is kept with this definition because the
  speed targets of issue 14 are stated against it; it includes passes the step never makes (``computeAllTerms``,
  ``computeMinverse``) and leaves out one it makes (``computeCoriolisMatrix``).
* :func:`pinocchio_calls` (``pinocchio_us``): exactly the Pinocchio calls of one control step
  (:meth:`nsppc.model.robot.Robot.dynamics_terms`: ``computeCoriolisMatrix``, ``crba`` in world convention,
  ``computeGeneralizedGravity``) plus those of one control period of the simulator's physics without
  disturbances (``aba`` in world convention: one per sub-step with semi-implicit Euler, four with RK4), each on
  its own ``Data`` as in a run (the controller's robot and the simulator's plant). What the step adds to it is
  the cost of the code around Pinocchio. ``tests/test_floors.py`` checks that one control step and one
  simulator step make these calls and no others.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from nsppc.model.robot import Robot
from nsppc.sim.simulator import Simulator

__all__ = ["floor_calls", "physics_aba_calls", "pinocchio_calls"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
#: ``aba`` calls per physics sub-step of each integrator (on a vector space, without point forces).
_ABA_PER_SUBSTEP = {"euler": 1, "rk4": 4}


def floor_calls(robot: Robot, q: FloatArray, v: FloatArray, h: float) -> Callable[[], None]:
    """The ``floor_us`` calls at a fixed state, on a new ``Data`` of the robot's model.

    Args:
        robot: The robot.
        q: Configuration ``(nq,)`` [rad].
        v: Velocity ``(nv,)`` [rad/s].
        h: Step of the ``integrate`` call [s].

    Returns:
        A function making the calls once (its results are discarded).
    """
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id
    tau0 = np.zeros(robot.nv)
    lwa = pin.LOCAL_WORLD_ALIGNED

    def floor() -> None:
        pin.computeAllTerms(model, data, q, v)
        pin.getFrameJacobian(model, data, fid, lwa)
        pin.getFrameClassicalAcceleration(model, data, fid, lwa)
        pin.computeMinverse(model, data, q)
        pin.aba(model, data, q, v, tau0)
        pin.integrate(model, q, h * v)

    return floor


def physics_aba_calls(simulator: Simulator) -> int:
    """The number of ``aba`` calls in one control period of ``simulator``'s physics.

    Args:
        simulator: A simulator whose plant's configuration space is a vector space, without disturbances.

    Returns:
        ``substeps`` times 1 (semi-implicit Euler) or 4 (RK4).

    Raises:
        ValueError: The plant is not on a vector space (its physics also calls ``integrate``) or the simulator
            has disturbances (point forces add ``forwardKinematics`` to each stage): neither is in the reference.
    """
    if not simulator.plant.is_vector_space:
        raise ValueError("pinocchio_calls: the plant's configuration space must be a vector space")
    if simulator.disturbances.active:
        raise ValueError("pinocchio_calls: the simulator must have no disturbances")
    return simulator.substeps * _ABA_PER_SUBSTEP[simulator.integrator]


def pinocchio_calls(
    robot: Robot, simulator: Simulator, q: FloatArray, v: FloatArray
) -> Callable[[], tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """The ``pinocchio_us`` calls at a fixed state: one control step's and one control period's physics.

    The control step's passes run on a new ``Data`` of ``robot``'s model, the physics' ``aba`` calls on a new
    ``Data`` of the simulator's plant, as the controller and the simulator each work on their own.

    Args:
        robot: The controller's robot.
        simulator: The simulator whose physics is timed (see :func:`physics_aba_calls` for what it may be).
        q: Configuration ``(nq,)`` [rad].
        v: Velocity ``(nv,)`` [rad/s].

    Returns:
        A function making the calls once and returning ``(M, C, g, q̈)`` (``q̈`` of the last ``aba`` call, at zero
        torque), for the tests to compare with the step's own terms.

    Raises:
        ValueError: See :func:`physics_aba_calls`.
    """
    n_aba = physics_aba_calls(simulator)
    model, data = robot.model, robot.model.createData()
    plant, plant_data = simulator.model, simulator.model.createData()
    tau0 = np.zeros(robot.nv)
    world = pin.Convention.WORLD

    def step() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        C = pin.computeCoriolisMatrix(model, data, q, v)
        M = pin.crba(model, data, q, world)
        g = pin.computeGeneralizedGravity(model, data, q)
        for _ in range(n_aba):
            a = pin.aba(plant, plant_data, q, v, tau0, world)
        return M, C, g, a

    return step
