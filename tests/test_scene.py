"""The replay's scene: frames at the frame rate, set points in 3-D, arrows along the force, camera framing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsppc.model.robot import Robot
from nsppc.sim.disturbances import PointForce
from nsppc.sim.simlog import SimLog
from nsppc.viz.errors import ReplayError
from nsppc.viz.scene import SceneBuilder, arrow_pose, camera_position, frames_at, setpoint_positions


def log_of(robot: Robot, t: np.ndarray) -> SimLog:
    K, n = len(t), robot.nv
    q = np.column_stack([0.3 + 0.1 * np.sin(t), 0.6 + 0.0 * t, -0.4 + 0.2 * t])
    zeros = np.zeros((K, n))
    return SimLog(
        t=t, q=q, v=zeros, tau=zeros, tau_cmd=zeros, tau_d=zeros, x=np.zeros((K, 2)), saturated=np.zeros(K, bool)
    )


def test_frames_are_the_nearest_logged_rows_at_the_frame_rate(planar: Robot) -> None:
    t = np.arange(0.0, 2.0, 0.003)
    frames = frames_at(log_of(planar, t), 30.0)
    assert len(frames.rows) == math.floor(t[-1] * 30.0 + 1e-9) + 1
    wanted = np.arange(len(frames.rows)) / 30.0
    for k in (0, 17, len(wanted) - 1):
        assert frames.rows[k] == int(np.argmin(np.abs(t - wanted[k])))
    np.testing.assert_array_equal(frames.times, t[frames.rows])


def test_scene_kinematics_is_the_robots(planar: Robot) -> None:
    log = log_of(planar, np.arange(0.0, 1.0, 0.01))
    builder = SceneBuilder(None, planar, log, frames_at(log, 10.0))
    for k, row in enumerate(builder.frames.rows):
        np.testing.assert_allclose(builder.ee[k], planar.ee_pose(log.q[row])[0], atol=1e-12)
    assert builder.radius() >= 0.3


def test_setpoints_become_positions() -> None:
    np.testing.assert_allclose(setpoint_positions(np.array([[1.0, 2.0]]), 0.5), [[1.0, 2.0, 0.5]])
    np.testing.assert_allclose(setpoint_positions(np.array([1.0, 2.0, 3.0, 9.0]), 0.0), [[1.0, 2.0, 3.0]])
    assert setpoint_positions(None, 0.0).shape == (0, 3)
    with pytest.raises(ReplayError, match="setpoints must be an array"):
        setpoint_positions(np.zeros((2, 1)), 0.0)
    with pytest.raises(ReplayError, match="finite"):
        setpoint_positions(np.array([[np.inf, 0.0]]), 0.0)


def test_arrow_points_along_the_force_with_its_tip_at_the_point() -> None:
    point, force = np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, -5.0])
    pose, scale = arrow_pose(point, force, 0.7)
    np.testing.assert_allclose(pose[:3, 3], point)
    np.testing.assert_allclose(pose[:3, :3] @ [0.0, 1.0, 0.0], force / 5.0, atol=1e-12)  # local +y along the force
    assert scale == [1.0, 0.7, 1.0]
    assert np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3))


def test_camera_looks_from_the_direction_at_a_distance_that_frames_the_radius() -> None:
    position = np.array(camera_position(2.0, (0.0, 0.0, 1.0)))  # from above, in meshcat's y-up camera frame
    np.testing.assert_allclose(position[[0, 2]], [0.0, 0.0], atol=1e-12)
    assert position[1] == pytest.approx(1.25 * 2.0 / math.sin(math.radians(37.5)))


def test_force_captions_number_the_forces_from_0(planar: Robot) -> None:
    log = log_of(planar, np.arange(0.0, 1.0, 0.01))
    builder = SceneBuilder(None, planar, log, frames_at(log, 10.0))
    zero = [PointForce(link, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) for link in ("link2", "link3")]
    assert builder.forces(zero) == ["force 0 on link2: 0 N", "force 1 on link3: 0 N"]
