"""The MuJoCo model of a plant: compiled from the same URDF as its Pinocchio model, and checked against it.

MuJoCo parses the URDF itself (its inertias, joint placements and axes), so the two engines share only the file.
The model is made to match what the Pinocchio model simulates:

* joints that the Pinocchio model locked (movable in the URDF, absent from the model) become fixed joints at 0,
  Pinocchio's neutral position of a revolute or prismatic joint;
* every link stays a body (``fusestatic`` off), so that a link's frame, a point force on it and a contact with it
  are read on the body of the same name; the joint of each body is at the body's origin, as in Pinocchio;
* the rotor armature is the Pinocchio model's (``model.armature``; example-robot-data's loader adds some that the
  URDF does not carry), joint damping, friction and limits are off, gravity is the Pinocchio model's;
* the URDF's visual and collision geometry is dropped (MuJoCo cannot read every mesh format); contact geometry is
  added only for declared obstacles (:mod:`nsppc.sim.obstacles`), otherwise contact is disabled;
* a plant whose masses were scaled after loading (``Robot.copy(mass_scale=..., mass_scales=...)``: each joint
  body's mass and rotational inertia times a factor, centre of mass kept) gets the same factor on every link that
  the joint body merges, which scales the merged body the same way (:func:`mass_factors`).

:func:`check_agreement` then compares the joint-space inertia matrices of both models at a few configurations and
refuses a plant that differs in any other way.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from nsppc.errors import SimulationError
from nsppc.model.robot import Robot
from nsppc.sim.obstacles import Obstacle, check_obstacles

__all__ = ["MOVABLE", "check_agreement", "compile_plant", "joint_bodies", "plant_spec", "urdf_path"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
#: URDF joint types that move (the rest are ``fixed``).
MOVABLE = frozenset({"revolute", "continuous", "prismatic", "floating", "planar"})
#: Largest relative difference of M(q) between the engines for the plant to count as the URDF's.
_AGREEMENT = 1e-8


def urdf_path(robot: Robot) -> Path:
    """The URDF file a robot was loaded from (``robot.source``: a path, or ``"example:<name>"``).

    Raises:
        SimulationError: The robot did not come from a URDF file that exists.
    """
    source = robot.source
    if source.startswith("example:"):
        import example_robot_data as erd

        return Path(erd.load(source.removeprefix("example:")).urdf)
    path = Path(source)
    if not path.is_file():
        raise SimulationError(
            f"the mujoco engine builds its plant from the URDF; {robot.name}'s source {source!r} is not a file"
        )
    return path


def _mesh_file(filename: str, urdf: Path) -> str:
    """A URDF mesh path as a file path: ``package://<pkg>/rest`` is looked up in the URDF's ancestor folders."""
    if not filename.startswith("package://"):
        return str((urdf.parent / filename).resolve())
    package, _, rest = filename.removeprefix("package://").partition("/")
    for folder in urdf.resolve().parents:
        for base in (folder / package, folder):
            if (base / rest).is_file():
                return str(base / rest)
    return str(urdf.parent / rest)


def _urdf_text(path: Path, model: pin.Model, collision: bool) -> str:
    """The URDF made ready for MuJoCo (see the module doc).

    Joints the Pinocchio model lacks (locked ones) become fixed. Visual geometry is dropped; collision geometry
    too unless ``collision``, in which case a link without any collides with its visual primitives (not meshes),
    and mesh paths become absolute.
    """
    root = ET.parse(path).getroot()
    kept = {model.names[i] for i in range(1, model.njoints)}
    for link in root.iter("link"):
        visuals, collisions = link.findall("visual"), link.findall("collision")
        for element in visuals + collisions:
            link.remove(element)
        if not collision:
            continue
        for element in collisions or [v for v in visuals if v.find("geometry/mesh") is None]:
            element.tag = "collision"
            link.append(element)
            for mesh in element.iter("mesh"):
                mesh.set("filename", _mesh_file(mesh.get("filename", ""), path))
    for joint in root.iter("joint"):
        if joint.get("type") in MOVABLE and joint.get("name") not in kept:
            joint.set("type", "fixed")
    mujoco_tag = ET.SubElement(root, "mujoco")
    ET.SubElement(mujoco_tag, "compiler", {"strippath": "false", "discardvisual": "false"})
    return ET.tostring(root, encoding="unicode")


def plant_spec(robot: Robot, obstacles: Sequence[Obstacle] = ()) -> mujoco.MjSpec:
    """The MuJoCo spec of a robot's plant, with its obstacles (checked) and the arm's collision geometry if any.

    Raises:
        SimulationError: The robot has a joint that is not revolute or prismatic with one coordinate, or its
            joints are not in the same order in both engines.
    """
    model = robot.model
    if model.nq != model.nv or model.nv != model.njoints - 1:
        raise SimulationError(
            f"the mujoco engine takes 1-DOF revolute or prismatic joints only; {robot.name} has others"
        )
    spec = mujoco.MjSpec.from_string(_urdf_text(urdf_path(robot), model, bool(obstacles)))
    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.balanceinertia = False
    spec.option.gravity = np.asarray(model.gravity.linear, dtype=float)
    spec.option.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_CONTACT
        | mujoco.mjtDisableBit.mjDSBL_LIMIT
        | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
        | mujoco.mjtDisableBit.mjDSBL_SPRING
        | mujoco.mjtDisableBit.mjDSBL_DAMPER
    )
    names = [model.names[i] for i in range(1, model.njoints)]
    if [joint.name for joint in spec.joints] != names:
        raise SimulationError(
            f"the joints of {robot.name} differ between the engines: MuJoCo {[j.name for j in spec.joints]}, "
            f"Pinocchio {names}"
        )
    armature = np.asarray(model.armature, dtype=float)
    for index, joint in enumerate(spec.joints):
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.damping = np.zeros(3)
        joint.frictionloss = 0.0
        joint.armature = float(armature[index])
    if obstacles:
        _add_obstacles(spec, obstacles)
    return spec


def _add_obstacles(spec: mujoco.MjSpec, obstacles: Sequence[Obstacle]) -> None:
    """Obstacles as world geometry, colliding with the arm's geometry only; contact enabled."""
    for geom in spec.geoms:  # the arm's: type 1 affinity 0, so that it does not collide with itself
        geom.contype, geom.conaffinity = 1, 0
    shapes = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
              "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}  # fmt: skip
    for obstacle in obstacles:
        geom = spec.worldbody.add_geom()
        geom.name = f"obstacle:{obstacle.name}"
        geom.type = shapes[obstacle.shape]
        geom.size = obstacle.mujoco_size()
        geom.pos = np.asarray(obstacle.position, dtype=float)
        quaternion = np.empty(4)
        mujoco.mju_mat2Quat(quaternion, obstacle.rotation().ravel())
        geom.quat = quaternion
        geom.contype, geom.conaffinity = 0, 1
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def joint_bodies(mj_model: mujoco.MjModel, model: pin.Model) -> list[int]:
    """The MuJoCo body of each Pinocchio joint (index 0, the universe: the world body 0)."""
    return [0] + [int(mj_model.jnt_bodyid[mj_model.joint(model.names[i]).id]) for i in range(1, model.njoints)]


def inertia_matrix(mj_model: mujoco.MjModel, mj_data: mujoco.MjData, q: FloatArray) -> FloatArray:
    """MuJoCo's joint-space inertia matrix at ``q`` (dense, ``(nv, nv)``) [kg m² or kg]."""
    mj_data.qpos[:] = q
    mujoco.mj_fwdPosition(mj_model, mj_data)
    dense = np.zeros((mj_model.nv, mj_model.nv))
    mujoco.mj_fullM(mj_model, mj_data, dense)
    return dense


def check_agreement(robot: Robot, mj_model: mujoco.MjModel, samples: int = 3) -> float:
    """The largest relative difference of M(q) between the engines on ``samples`` seeded configurations.

    Raises:
        SimulationError: It exceeds 1e-8 (the plant is not the URDF's, with its masses scaled at most).
    """
    model, data, mj_data = robot.model, robot.model.createData(), mujoco.MjData(mj_model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(samples):
        q = rng.uniform(-1.5, 1.5, model.nq)
        expected = pin.crba(model, data, q)
        expected = np.triu(expected) + np.triu(expected, 1).T
        got = inertia_matrix(mj_model, mj_data, q)
        worst = max(worst, float(np.max(np.abs(got - expected)) / np.max(np.abs(expected))))
    if worst > _AGREEMENT:
        raise SimulationError(
            f"the MuJoCo model of {robot.name} differs from its Pinocchio plant (M(q) by {worst:.2g} relative): the "
            "mujoco engine simulates the URDF's links, with their masses scaled at most"
        )
    return worst


def mass_factors(mj_model: mujoco.MjModel, model: pin.Model) -> FloatArray:
    """Per MuJoCo body, the Pinocchio joint body's mass over the URDF mass of the links it merges [-].

    A body belongs to the joint of its nearest ancestor (itself included) that has one; the bodies fixed to the
    world, and joint bodies without mass, get 1.
    """
    owner = np.zeros(mj_model.nbody, dtype=int)  # the Pinocchio joint of each body (0: fixed to the world)
    for body in range(1, mj_model.nbody):
        if mj_model.body_jntnum[body]:
            owner[body] = model.getJointId(mj_model.joint(int(mj_model.body_jntadr[body])).name)
        else:
            owner[body] = owner[int(mj_model.body_parentid[body])]
    factors = np.ones(mj_model.nbody)
    for joint in range(1, model.njoints):
        bodies = owner == joint
        urdf_mass = float(np.sum(mj_model.body_mass[bodies]))
        if urdf_mass > 0.0:
            factors[bodies] = model.inertias[joint].mass / urdf_mass
    return factors


def _compile(spec: mujoco.MjSpec, name: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as error:
        raise SimulationError(f"MuJoCo could not compile the plant of {name}: {error}") from error


def compile_plant(robot: Robot, obstacles: Sequence[Obstacle] = ()) -> mujoco.MjModel:
    """Compile a robot's plant with its obstacles (:func:`plant_spec`), its links' masses scaled as the plant's.

    Raises:
        SimulationError: MuJoCo cannot compile it, or it does not agree with the Pinocchio model.
    """
    spec = plant_spec(robot, check_obstacles(obstacles))
    mj_model = _compile(spec, robot.name)
    factors = mass_factors(mj_model, robot.model)
    if np.any(np.abs(factors - 1.0) > 1e-15):
        for body in range(1, mj_model.nbody):
            link = spec.body(mj_model.body(body).name)
            link.mass *= factors[body]
            if np.all(np.isfinite(link.fullinertia)):
                link.fullinertia = link.fullinertia * factors[body]
            else:
                link.inertia = link.inertia * factors[body]
        mj_model = _compile(spec, robot.name)
    check_agreement(robot, mj_model)
    return mj_model
