"""What ``nsppc info`` prints: the example robots, or the joints and frames of one robot (a URDF or an example).

A new config needs the names of a robot's frames (``robot.ee_frame``, a force's ``link``) and joints
(``robot.locked_joints``), how many numbers a configuration takes (``q0``: one per coordinate, two for a
continuous joint) and the limits; :func:`describe` gives all of them from the model Pinocchio builds.
"""

from __future__ import annotations

from pathlib import Path

import pinocchio as pin

from nsppc.errors import URDFError
from nsppc.model.loading import EXAMPLE_DEFAULTS, load_example, load_urdf, reduce_model

__all__ = ["continuous_joints", "describe", "effort_unit", "example_names"]

#: Pinocchio's joint kinds by the start of their short name, as a URDF would call them.
_KINDS = (("JointModelRUB", "continuous"), ("JointModelR", "revolute"), ("JointModelP", "prismatic"))


def effort_unit(model: pin.Model, index: int) -> str:
    """The unit of the effort (torque or force) at velocity index ``index``: ``"N"`` if prismatic, else ``"N m"``."""
    for joint in list(model.joints)[1:]:
        if joint.idx_v <= index < joint.idx_v + joint.nv:
            return "N" if joint.shortname().startswith("JointModelP") else "N m"
    raise IndexError(f"velocity index {index} is not in 0..{model.nv - 1}")


def continuous_joints(model: pin.Model) -> list[str]:
    """The joints whose configuration is two numbers (cos θ, sin θ) for one velocity: URDF ``continuous`` joints."""
    pairs = zip(list(model.joints)[1:], list(model.names)[1:], strict=True)
    return [name for joint, name in pairs if joint.nq > joint.nv]


def example_names() -> list[str]:
    """The names ``robot.example`` accepts (example-robot-data's robots), sorted."""
    import example_robot_data as erd

    return sorted(erd.robots_loader.ROBOTS)


def describe(target: str) -> str:
    """A text description of a robot: its coordinates, its joints with their limits, and its frames.

    Args:
        target: A URDF file, or an example-robot-data name.

    Returns:
        Several lines: the counts ``nq`` and ``nv``, one line per joint (kind, configuration index, limits [rad
        or m], effort limit [N m or N]), then the body frames (valid ``ee_frame`` and ``link`` values) and the
        other frames.

    Raises:
        URDFError: The file is a directory, missing, or not a valid URDF.
        RobotModelError: ``target`` is neither a file nor a known example name.
    """
    path = Path(target)
    if path.is_dir():
        raise URDFError(f"{target} is a directory, expected a .urdf file or an example robot's name")
    if path.suffix == ".urdf" or path.is_file():
        model, _ = load_urdf(path)
        head = f"{target}: URDF"
    else:
        frame, locked = EXAMPLE_DEFAULTS.get(target, ("(none: give robot.ee_frame)", ()))
        full = load_example(target, frame, None)[0]
        model = reduce_model(target, pin.Model(full), None, locked, None)[0]  # what a config gets by default
        head = f"{target}: example robot, default ee_frame {frame}, locked by default: {', '.join(locked) or 'none'}"
        if locked:
            head += f" (nq {full.nq}, nv {full.nv} with none locked: robot.locked_joints: [])"
    counts = f"  nq {model.nq} (numbers in q0), nv {model.nv} (velocities, torques)"
    lines = [head, counts, "  joints:"]
    for joint, name in zip(list(model.joints)[1:], list(model.names)[1:], strict=True):
        short = joint.shortname()
        kind = next((k for prefix, k in _KINDS if short.startswith(prefix)), short)
        q = joint.idx_q
        unit, force = ("m", "N") if kind == "prismatic" else ("rad", "N m")
        low, high = model.lowerPositionLimit[q], model.upperPositionLimit[q]
        limits = "" if kind == "continuous" else f" [{low:.4g}, {high:.4g}] {unit}"
        extra = " (2 numbers in q: cos θ, sin θ; or give q0 as nv angles)" if joint.nq > joint.nv else ""
        effort = model.effortLimit[joint.idx_v]
        lines.append(f"    {name}: {kind}, q[{q}]{limits}, effort {effort:.4g} {force}{extra}")
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    others = [f.name for f in model.frames if f.type == pin.FrameType.OP_FRAME]
    lines.append(f"  body frames (ee_frame, a force's link): {', '.join(bodies)}")
    if others:
        lines.append(f"  other frames (ee_frame): {', '.join(others)}")
    return "\n".join(lines)
