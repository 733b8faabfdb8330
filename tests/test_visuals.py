"""The robot's visual geometry as meshcat objects (:mod:`nsppc.viz.visuals`): sizes, axes, meshes, refusals."""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import pinocchio as pin
import pytest

from nsppc.model.robot import Robot
from nsppc.viz.visuals import UnsupportedGeometryError, add_visuals


class Recorder:
    """A stand-in for :class:`meshcat.Visualizer` that keeps what each node was given."""

    def __init__(self) -> None:
        self.objects: dict[str, Any] = {}
        self.transforms: dict[str, np.ndarray] = {}

    def __getitem__(self, path: str) -> Recorder.Node:
        return Recorder.Node(self, path)

    class Node:
        def __init__(self, owner: Recorder, path: str) -> None:
            self.owner, self.path = owner, path

        def set_object(self, geometry: Any, material: Any) -> None:
            self.owner.objects[self.path] = (geometry, material)

        def set_transform(self, matrix: np.ndarray) -> None:
            self.owner.transforms[self.path] = np.asarray(matrix)


def one_object(geometry: Any, **fields: Any) -> pin.GeometryModel:
    model = pin.GeometryModel()
    obj = pin.GeometryObject("thing", 0, pin.SE3.Identity(), geometry)
    for name, value in fields.items():
        setattr(obj, name, value)
    model.addGeometryObject(obj)
    return model


def test_primitives_have_the_urdf_sizes_and_colours() -> None:
    vis = Recorder()
    box = one_object(coal.Box(0.2, 0.4, 0.6), meshColor=np.array([1.0, 0.5, 0.0, 0.25]))
    add_visuals(vis, box, "r")  # type: ignore[arg-type]
    geometry, material = vis.objects["r/thing/shape"]
    assert geometry.lengths == pytest.approx([0.2, 0.4, 0.6])  # meshcat takes full lengths, coal half-sides
    assert material.color == 0xFF8000 and material.opacity == 0.25 and material.transparent
    sphere = one_object(coal.Sphere(0.3))
    add_visuals(vis, sphere, "s")  # type: ignore[arg-type]
    assert vis.objects["s/thing/shape"][0].radius == pytest.approx(0.3)


def test_a_cylinder_is_turned_from_meshcat_y_to_urdf_z() -> None:
    vis = Recorder()
    add_visuals(vis, one_object(coal.Cylinder(0.1, 0.8)), "r")  # type: ignore[arg-type]
    geometry, _ = vis.objects["r/thing/shape"]
    assert geometry.height == pytest.approx(0.8) and geometry.radiusTop == pytest.approx(0.1)
    local = vis.transforms["r/thing/shape"]
    np.testing.assert_allclose(local[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-12)  # meshcat's axis -> z
    assert math.isclose(np.linalg.det(local[:3, :3]), 1.0)


def test_mesh_files_load_with_their_scale(panda: Robot) -> None:
    vis = Recorder()
    visual = panda.visual_model
    visual.geometryObjects[1].meshScale = np.array([2.0, 2.0, 2.0])
    try:
        nodes = add_visuals(vis, visual, "panda")  # type: ignore[arg-type]
    finally:
        visual.geometryObjects[1].meshScale = np.ones(3)
    assert [i for i, _ in nodes] == list(range(visual.ngeoms))
    name = visual.geometryObjects[1].name
    assert vis.objects[f"panda/{name}/shape"][0].mesh_format == "dae"
    np.testing.assert_allclose(np.diag(vis.transforms[f"panda/{name}/shape"]), [2.0, 2.0, 2.0, 1.0])


def test_a_geometry_it_cannot_draw_is_named_and_nothing_is_added() -> None:
    vis = Recorder()
    model = one_object(coal.Ellipsoid(0.1, 0.2, 0.3))
    with pytest.raises(UnsupportedGeometryError, match=r"visual 'thing': a Ellipsoid .*box, sphere, cylinder"):
        add_visuals(vis, model, "r")  # type: ignore[arg-type]
    assert vis.objects == {}
