"""The robot's visual geometry as meshcat objects: primitives of the URDF and mesh files.

Each geometry object of Pinocchio's visual model becomes two nodes: ``<root>/<name>``, whose transform is the
object's pose in the world (what the animation moves), and ``<root>/<name>/shape``, which holds the meshcat object
with a fixed local transform (the mesh's scale; a quarter turn for cylinders, which meshcat builds along ``y`` and
the URDF along ``z``). The replay draws these itself rather than through ``pinocchio.visualize``, whose import
loads every visualizer Pinocchio knows (half a second of a warm run, for one of them).

>>> nodes = add_visuals(vis, robot.visual_model, "nsppc/robot/visuals")   # doctest: +SKIP
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import coal  # type: ignore[import-untyped]
import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np
import pinocchio as pin

__all__ = ["UnsupportedGeometryError", "add_visuals"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

_MESH_LOADERS = {
    ".dae": mg.DaeMeshGeometry.from_file,
    ".stl": mg.StlMeshGeometry.from_file,
    ".obj": mg.ObjMeshGeometry.from_file,
}
#: Meshcat cylinders lie along y, URDF (coal) cylinders along z: a quarter turn about x maps one to the other.
_CYLINDER_AXIS = mtf.rotation_matrix(math.pi / 2, [1.0, 0.0, 0.0])


class UnsupportedGeometryError(Exception):
    """A visual geometry this module cannot draw (a type or mesh format it does not know)."""


def _shape(geometry_object: pin.GeometryObject) -> tuple[mg.Geometry, FloatArray]:
    """The meshcat geometry of one visual object and its local transform (scale, axis)."""
    geometry = geometry_object.geometry
    path = Path(geometry_object.meshPath) if geometry_object.meshPath else None
    scale = np.diag([*np.asarray(geometry_object.meshScale, dtype=float), 1.0])
    if isinstance(geometry, coal.Box):
        return mg.Box(2.0 * np.asarray(geometry.halfSide)), scale
    if isinstance(geometry, coal.Sphere):
        return mg.Sphere(geometry.radius), scale
    if isinstance(geometry, coal.Cylinder):
        return mg.Cylinder(2.0 * geometry.halfLength, geometry.radius), scale @ _CYLINDER_AXIS
    if path is not None and path.suffix.lower() in _MESH_LOADERS and path.is_file():
        return _MESH_LOADERS[path.suffix.lower()](str(path)), scale
    kind = type(geometry).__name__
    where = f" from {path}" if path is not None else ""
    raise UnsupportedGeometryError(
        f"visual {geometry_object.name!r}: a {kind}{where} (drawn: box, sphere, cylinder, "
        f"and {', '.join(sorted(_MESH_LOADERS))} meshes)"
    )


def _material(geometry_object: pin.GeometryObject) -> mg.MeshPhongMaterial:
    red, green, blue, alpha = (float(c) for c in geometry_object.meshColor)
    color = (round(255 * red) << 16) + (round(255 * green) << 8) + round(255 * blue)
    return mg.MeshPhongMaterial(color=color, opacity=alpha, transparent=alpha < 1.0)


def add_visuals(vis: meshcat.Visualizer, visual: pin.GeometryModel, root: str) -> list[tuple[int, str]]:
    """Add every visual object of ``visual`` under ``root`` (see the module docstring).

    Args:
        vis: The meshcat visualizer.
        visual: Pinocchio's visual model of the robot.
        root: The meshcat path that holds the robot.

    Returns:
        For each object, its index in ``visual`` and the node whose transform is its pose in the world.

    Raises:
        UnsupportedGeometryError: An object this module cannot draw; nothing has been added then.
    """
    shapes = [(i, obj, *_shape(obj)) for i, obj in enumerate(visual.geometryObjects)]
    nodes = []
    for i, obj, geometry, local in shapes:
        node = f"{root}/{obj.name}"
        vis[f"{node}/shape"].set_object(geometry, _material(obj))
        vis[f"{node}/shape"].set_transform(local)
        nodes.append((i, node))
    return nodes
