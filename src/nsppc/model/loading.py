"""Building the Pinocchio model of an arm: from a URDF or example-robot-data, with locked joints and gravity.

These are the steps behind :meth:`nsppc.model.robot.Robot.from_urdf`, :meth:`~nsppc.model.robot.Robot.from_example`
and :meth:`~nsppc.model.robot.Robot.copy`; each returns new Pinocchio objects and leaves its inputs as they were.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from nsppc.errors import NsppcWarning, RobotModelError, URDFError, did_you_mean, list_choices
from nsppc.model.terms import FloatArray
from nsppc.model.urdf_check import validate_urdf

__all__ = [
    "EXAMPLE_DEFAULTS",
    "as_vector",
    "is_vector_space",
    "load_example",
    "load_urdf",
    "reduce_model",
    "scale_masses",
]

#: Defaults for :meth:`nsppc.model.robot.Robot.from_example`: name -> (end-effector frame, joints locked by default).
EXAMPLE_DEFAULTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "panda": ("panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
}


def as_vector(value: Sequence[float] | FloatArray, size: int, name: str) -> FloatArray:
    """``value`` as a finite float array of shape ``(size,)``.

    Raises:
        RobotModelError: Another shape, or a non-finite entry; the message names ``name``.
    """
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise RobotModelError(f"{name} must have {size} entries, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise RobotModelError(f"{name} must be finite, got {array.tolist()}")
    return array


def load_urdf(
    path: str | os.PathLike[str], package_dirs: Sequence[str | os.PathLike[str]] = ()
) -> tuple[pin.Model, pin.GeometryModel | None]:
    """The model and visual geometry of a URDF file, after our own checks (:func:`validate_urdf`).

    Args:
        path: The URDF file.
        package_dirs: Folders where ``package://`` mesh paths are looked up (default: the URDF's folder).

    Returns:
        ``(model, visual)``; ``visual`` is ``None`` when the meshes cannot be found (the replay then has no
        geometry).

    Raises:
        URDFError: The file is missing, malformed or describes a non-physical or broken tree.
    """
    urdf = Path(path)
    validate_urdf(urdf)
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (ValueError, RuntimeError) as error:  # validate_urdf catches what we know; this is the rest
        raise URDFError(f"{urdf}: Pinocchio could not build a model: {error}") from error
    dirs = [str(d) for d in package_dirs] or [str(urdf.parent)]
    try:
        visual: pin.GeometryModel | None = pin.buildGeomFromUrdf(model, str(urdf), pin.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError):
        warnings.warn(f"{urdf}: its visual meshes could not be loaded: the replay has no geometry", NsppcWarning,
                      stacklevel=2)  # fmt: skip
        visual = None  # meshes that cannot be found only cost the replay its geometry
    if visual is not None:
        roots = [Path(d).resolve() for d in dirs] + [urdf.resolve().parent.parent]  # <package>/urdf/x.urdf
        visual = _contained_meshes(visual, roots, urdf)
    return model, visual


#: The mesh files a visual may name (what the replay draws).
MESH_SUFFIXES = (".dae", ".obj", ".stl")


def _contained_meshes(visual: pin.GeometryModel, roots: Sequence[Path], urdf: Path) -> pin.GeometryModel:
    """``visual`` without the objects whose mesh is not a mesh file inside one of ``roots`` (one warning each).

    A URDF names its meshes by path; a path that leaves the URDF's package (``../../elsewhere/x.stl``), that is not
    a mesh (``/etc/passwd``) or that does not exist is never read: the replay embeds the files it draws, so such a
    path would copy an arbitrary file into ``replay.html``. The roots are the ``package://`` folders and the folder
    above the URDF's (a ROS package's ``urdf/`` beside its ``meshes/``).
    """
    kept = pin.GeometryModel()
    for obj in visual.geometryObjects:
        mesh = obj.meshPath
        if mesh and not mesh.startswith(("BOX", "SPHERE", "CYLINDER", "CAPSULE")) and Path(mesh).suffix:
            path = Path(mesh).resolve()
            inside = any(path.is_relative_to(root) for root in roots)
            if not (inside and path.suffix.lower() in MESH_SUFFIXES and path.is_file()):
                reason = "outside the URDF's package" if not inside else "not a mesh file that exists"
                warnings.warn(f"{urdf}: visual {obj.name!r} dropped: its mesh {mesh} is {reason}", NsppcWarning,
                              stacklevel=3)  # fmt: skip
                continue
        kept.addGeometryObject(obj)
    return kept


def load_example(
    name: str, ee_frame: str | None, locked_joints: Sequence[str] | None
) -> tuple[pin.Model, pin.GeometryModel | None, str, tuple[str, ...]]:
    """A robot of the ``example-robot-data`` package, with its default frame and locked joints filled in.

    Args:
        name: The example name, for example ``"panda"``.
        ee_frame: The end-effector frame, or ``None`` for the example's default (:data:`EXAMPLE_DEFAULTS`).
        locked_joints: Joints to lock, or ``None`` for the example's default.

    Returns:
        ``(model, visual, ee_frame, locked_joints)``.

    Raises:
        RobotModelError: Unknown example name, or no frame given for an example without a default.
    """
    import example_robot_data as erd

    names = sorted(erd.robots_loader.ROBOTS)
    if name not in names:
        raise RobotModelError(
            f"unknown example robot {name!r}{did_you_mean(name, names)}; examples include: {list_choices(names, 15)}"
        )
    default_frame, default_locked = EXAMPLE_DEFAULTS.get(name, (None, ()))
    frame = ee_frame if ee_frame is not None else default_frame
    if frame is None:
        raise RobotModelError(f"example robot {name!r} has no default ee_frame: give one")
    loaded = erd.load(name)
    locked = tuple(locked_joints) if locked_joints is not None else default_locked
    return loaded.model, loaded.visual_model, frame, locked


def reduce_model(
    name: str,
    model: pin.Model,
    visual: pin.GeometryModel | None,
    locked_joints: Sequence[str],
    gravity: Sequence[float] | None,
) -> tuple[pin.Model, pin.GeometryModel | None]:
    """The model with ``locked_joints`` removed (held at their neutral position) and its gravity set.

    Args:
        name: The robot's name, for messages.
        model: The full model (changed in place only when no joint is locked and ``gravity`` is given).
        visual: Its visual geometry, reduced with it, or ``None``.
        locked_joints: Joints to remove.
        gravity: Gravity vector in the world frame [m/s²], or ``None`` to keep the model's.

    Returns:
        ``(model, visual)``.

    Raises:
        RobotModelError: An unknown joint, or a gravity that is not 3 finite numbers.
    """
    if locked_joints:
        joint_names = [model.names[i] for i in range(1, model.njoints)]
        ids = []
        for joint in locked_joints:
            if not model.existJointName(joint):
                raise RobotModelError(
                    f"unknown joint to lock {joint!r} in {name}; joints: {list_choices(joint_names, 40)}"
                )
            ids.append(model.getJointId(joint))
        reference = pin.neutral(model)
        if visual is not None:
            model, visual = pin.buildReducedModel(model, visual, ids, reference)
        else:
            model = pin.buildReducedModel(model, ids, reference)
    if gravity is not None:
        model.gravity.linear = as_vector(gravity, 3, "gravity")
    return model, visual


def scale_masses(
    model: pin.Model, name: str, mass_scale: float = 1.0, mass_scales: Sequence[float] | None = None
) -> pin.Model:
    """A copy of ``model`` with the links' masses and rotational inertias scaled (centres of mass kept).

    Args:
        model: The model (left as it is).
        name: The robot's name, for messages.
        mass_scale: Factor applied to every body (> 0) [-].
        mass_scales: Optional factors, one per joint body (``model.inertias[1:]``, in joint order; each > 0)
            [-], applied on top of ``mass_scale``: body ``i`` gets ``mass_scale · mass_scales[i − 1]``.

    Returns:
        The new model.

    Raises:
        RobotModelError: A factor is not positive and finite, or ``mass_scales`` does not have one entry per
            joint body.
    """
    if not (np.isfinite(mass_scale) and mass_scale > 0):
        raise RobotModelError(f"mass_scale must be a positive number, got {mass_scale}")
    model = pin.Model(model)
    bodies = model.njoints - 1
    if mass_scales is None:
        factors = np.full(bodies, float(mass_scale))
    else:
        try:
            per_body = np.array(mass_scales, dtype=float)
        except (TypeError, ValueError):
            raise RobotModelError(f"mass_scales must be {bodies} positive numbers, got {mass_scales!r}") from None
        if per_body.shape != (bodies,):
            raise RobotModelError(
                f"mass_scales must have {bodies} entries (one per joint body of {name}), got shape {per_body.shape}"
            )
        if not np.all(np.isfinite(per_body) & (per_body > 0)):
            raise RobotModelError(f"mass_scales must be positive and finite, got {per_body.tolist()}")
        factors = mass_scale * per_body
    for i in range(1, model.njoints):
        factor = float(factors[i - 1])
        if factor != 1.0:
            inertia = model.inertias[i]
            model.inertias[i] = pin.Inertia(inertia.mass * factor, inertia.lever.copy(), inertia.inertia * factor)
    return model


def is_vector_space(model: pin.Model) -> bool:
    """Whether ``pin.integrate(model, q, dq)`` is ``q + dq`` (checked on random vectors).

    True when every joint is revolute or prismatic with a bounded range; a continuous joint is a circle and a
    free joint is SE(3).
    """
    if model.nq != model.nv:
        return False
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(-1.0, 1.0, model.nq)
        dq = rng.uniform(-1.0, 1.0, model.nv)
        if not np.array_equal(pin.integrate(model, q, dq), q + dq):
            return False
    return True
