"""Obstacles: the config section, the contact the MuJoCo engine makes with them, and its record (issue 19)."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import PLANAR_CONFIG, ROOT
from nsppc.config import load_config, parse_config
from nsppc.errors import ConfigError, SimulationError
from nsppc.experiment import build_scenario, run_scenario
from nsppc.sim.contacts import ContactRecord, contact_json, contact_record
from nsppc.sim.obstacles import Obstacle, check_obstacles
from nsppc.sim.simlog import SimLog


def config_with(obstacles: Any, engine: str = "mujoco") -> Any:
    data = copy.deepcopy(PLANAR_CONFIG)
    data["obstacles"] = obstacles
    data["simulation"] = {"engine": engine}
    return parse_config(data, ROOT, "test")


def test_obstacles_are_parsed_named_and_checked() -> None:
    sphere = {"shape": "sphere", "size": [0.1], "position": [1.0, 1.0, 0.0]}
    capsule = {"shape": "capsule", "size": [0.05, 0.3], "position": [0, 0, 0], "rpy": [0, 1.57, 0], "name": "post"}
    config = config_with([sphere, capsule])
    assert [o.name for o in config.obstacles] == ["obstacle0", "post"]
    assert config.obstacles[1].mujoco_size() == [0.05, 0.15, 0.0]
    with pytest.raises(ConfigError, match=r"obstacles\[0\].shape: 'cube' is not one of box, sphere, capsule"):
        config_with([{"shape": "cube", "size": [1, 1, 1], "position": [0, 0, 0]}])
    with pytest.raises(ConfigError, match=r"obstacles\[0\]: obstacle obstacle0: size \(radius, length\)"):
        config_with([{"shape": "capsule", "size": [0.1], "position": [0, 0, 0]}])
    with pytest.raises(ConfigError, match="size must be positive"):
        config_with([{"shape": "box", "size": [0.1, 0.0, 0.1], "position": [0, 0, 0]}])
    with pytest.raises(ConfigError, match="names must differ"):
        config_with([{"size": [0.1, 0.1, 0.1], "position": [0, 0, 0], "name": "a"}] * 2)
    with pytest.raises(ConfigError, match="obstacles need the mujoco engine"):
        build_scenario(config_with([{"size": [0.1, 0.1, 0.1], "position": [5, 5, 0]}], engine="pinocchio"))
    with pytest.raises(SimulationError, match="rpy"):
        check_obstacles([Obstacle("sphere", [0.1], [0, 0, 0], [0, 0])])


def test_an_obstacle_rotation_is_roll_pitch_yaw() -> None:
    rotation = Obstacle("box", [1, 1, 1], [0, 0, 0], [0.0, 0.0, np.pi / 2]).rotation()
    assert np.allclose(rotation @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_a_contact_record_counts_steps_and_peaks_per_link() -> None:
    force = np.array([[0.0, 0.0], [2.0, 0.0], [5.0, 1.0], [0.0, 3.0]])
    record = ContactRecord(np.arange(4.0), ("a", "b"), force)
    assert record.to_json_dict() == {
        "steps_in_contact": 3,
        "peak_force_N": 5.0,
        "links": {"a": {"steps_in_contact": 2, "peak_force_N": 5.0}, "b": {"steps_in_contact": 2, "peak_force_N": 3.0}},
    }


def test_the_pushed_elbow_meets_the_box_and_the_hand_stays_in_its_funnel() -> None:
    config = load_config(ROOT / "configs" / "panda_obstacle.yaml")
    duration = config.reference.move_time + config.reference.hold_time  # the first move and hold
    config = dataclasses.replace(config, simulation=dataclasses.replace(config.simulation, duration=duration))
    result = run_scenario(build_scenario(config))
    assert result.metrics.funnel_violations == 0
    record = contact_record(result.scenario.simulator, result.log)
    assert record is not None and "panda_link3" in record.links
    touching = record.force.max(axis=1) > 0
    assert not touching[record.t < config.reference.move_time].any()  # the move is free; the push brings contact
    assert touching[-500:].all()  # leaning on the box at the end of the hold
    assert 1.0 < record.force[-1].max() < 60.0  # [N]: the 20 N push, through the arm's levers
    summary = contact_json(result.scenario.simulator, result.log)["contact"]
    assert summary["steps_in_contact"] == int(touching.sum()) > 1000
    free = dataclasses.replace(config, obstacles=())
    assert contact_json(build_scenario(free).simulator, result.log) == {}


class FakeNode:
    """A meshcat node that records what it is given."""

    def __init__(self, scene: dict[str, Any], path: str) -> None:
        self.scene, self.path = scene, path

    def __getitem__(self, name: str) -> FakeNode:
        return FakeNode(self.scene, f"{self.path}/{name}")

    def set_object(self, geometry: Any, material: Any = None) -> None:
        self.scene.setdefault(self.path, {})["object"] = type(geometry).__name__

    def set_transform(self, matrix: Any) -> None:
        self.scene.setdefault(self.path, {})["transform"] = np.asarray(matrix)


def test_the_replay_draws_each_obstacle_at_its_pose(panda: Any) -> None:
    from nsppc.viz.scene import SceneBuilder, frames_at

    q = np.tile(panda.neutral(), (3, 1))
    log = SimLog(np.arange(3.0), q, q * 0, q * 0, q * 0, q * 0, np.zeros((3, 3)), np.zeros(3, dtype=bool))
    scene: dict[str, Any] = {}
    builder = SceneBuilder(FakeNode(scene, ""), panda, log, frames_at(log, 30.0))
    builder.obstacles(check_obstacles([
        Obstacle("box", [0.1, 0.2, 0.3], [0.5, 0.0, 0.2], [0.0, 0.0, np.pi / 2], "wall"),
        Obstacle("capsule", [0.05, 0.4], [0.0, 0.5, 0.3], name="post"),
    ]))  # fmt: skip
    wall = scene["/nsppc/obstacles/wall"]
    assert wall["object"] == "Box"
    assert np.allclose(wall["transform"][:3, 3], [0.5, 0.0, 0.2])
    assert np.allclose(wall["transform"][:3, 0], [0.0, 1.0, 0.0])
    assert scene["/nsppc/obstacles/post/body"]["object"] == "Cylinder"
    assert np.allclose(scene["/nsppc/obstacles/post/top"]["transform"][:3, 3], [0.0, 0.0, 0.2])


def test_the_contact_figure_is_written(tmp_path: Path) -> None:
    from nsppc.viz.contact_plot import plot_contact

    record = ContactRecord(np.linspace(0.0, 1.0, 50), ("link3",), np.linspace(0.0, 10.0, 50)[:, None])
    path = plot_contact(record, None, tmp_path / "contact.png", "test")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    empty = ContactRecord(np.linspace(0.0, 1.0, 5), (), np.zeros((5, 0)))
    assert plot_contact(empty, None, tmp_path / "none.png").stat().st_size > 0
