"""What a URDF does not say of an arm: the rotor inertia of its drives and the payload it carries.

A URDF gives the links' inertials. A geared drive adds the rotor's inertia reflected through the gear,
``A = r² I_rotor`` (the armature): Pinocchio's ``model.armature``, added to the diagonal of ``M(q)`` by CRBA and
taken into account by ABA. A payload is a point mass fixed to a link. Both give new models and leave their inputs
as they were; :func:`with_drive` applies them to a :class:`~nsppc.model.robot.Robot`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from nsppc.errors import RobotModelError, did_you_mean, list_choices
from nsppc.model.robot import Robot
from nsppc.model.terms import FloatArray

__all__ = ["Payload", "add_armature", "add_payload", "with_drive"]


@dataclass(frozen=True)
class Payload:
    """A point mass carried by a link.

    Attributes:
        link: The link that carries it (a body frame of the model: a URDF link's name).
        mass: Its mass [kg] (> 0).
        com: Its position in the link's frame [m].
    """

    link: str
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)


def add_armature(model: pin.Model, armature: Sequence[float] | FloatArray) -> pin.Model:
    """A copy of ``model`` whose joints have ``armature`` [kg m² or kg] more rotor inertia (one value per joint).

    Raises:
        RobotModelError: Not one finite value >= 0 per joint.
    """
    added = np.asarray(armature, dtype=float)
    if added.shape != (model.nv,) or not np.all(np.isfinite(added) & (added >= 0.0)):
        raise RobotModelError(f"armature must be {model.nv} finite values >= 0 [kg m²], got {added.tolist()}")
    model = pin.Model(model)
    model.armature = np.asarray(model.armature, dtype=float) + added
    return model


def payload_joint(model: pin.Model, payload: Payload) -> tuple[int, pin.SE3]:
    """The joint that carries ``payload``'s link and the link's placement in that joint's frame.

    Raises:
        RobotModelError: No body frame of that name (the message lists the links).
    """
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    if payload.link not in links:
        raise RobotModelError(
            f"payload link {payload.link!r} is not a link of the model{did_you_mean(payload.link, links)}; "
            f"links: {list_choices(links, 40)}"
        )
    frame = model.frames[model.getFrameId(payload.link, pin.FrameType.BODY)]
    return int(frame.parentJoint), frame.placement


def add_payload(model: pin.Model, payload: Payload) -> pin.Model:
    """A copy of ``model`` with ``payload`` added to the inertia of the joint body that carries its link.

    Raises:
        RobotModelError: An unknown link, or a mass that is not finite and > 0.
    """
    if not (np.isfinite(payload.mass) and payload.mass > 0.0):
        raise RobotModelError(f"payload mass must be finite and > 0 [kg], got {payload.mass}")
    joint, placement = payload_joint(model, payload)
    model = pin.Model(model)
    point = placement.act(np.asarray(payload.com, dtype=float))  # the centre of mass in the joint's frame [m]
    model.inertias[joint] = model.inertias[joint] + pin.Inertia(payload.mass, point, np.zeros((3, 3)))
    return model


def with_drive(robot: Robot, armature: Sequence[float] | FloatArray | None = None,
               payload: Payload | None = None) -> Robot:
    """A new robot: ``robot`` with rotor inertia added to its joints and a payload on a link (each optional).

    Raises:
        RobotModelError: See :func:`add_armature` and :func:`add_payload`.
    """
    model = pin.Model(robot.model)
    if armature is not None:
        model = add_armature(model, armature)
    if payload is not None:
        model = add_payload(model, payload)
    visual = robot.visual_model.copy() if robot.visual_model is not None else None
    return Robot(robot.name, model, visual, robot.ee_frame, robot.task, robot.source)
