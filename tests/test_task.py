"""Task error coordinates: ė and ë = J_e q̈ + b against finite differences, position and pose tasks."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PANDA_READY
from nsppc import RefSample, Robot
from nsppc.control.so3 import exp3
from nsppc.control.task import task_error


def moving_reference(t: float, with_rotation: bool) -> RefSample:
    """A reference with non-zero velocity and acceleration (analytic)."""
    p = np.array([0.4 + 0.1 * np.sin(t), 0.1 * np.cos(2 * t), 0.5 + 0.05 * t**2])
    pd = np.array([0.1 * np.cos(t), -0.2 * np.sin(2 * t), 0.1 * t])
    pdd = np.array([-0.1 * np.sin(t), -0.4 * np.cos(2 * t), 0.1])
    if not with_rotation:
        return RefSample(p, pd, pdd)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    angle, rate, accel = 0.4 * t**2, 0.8 * t, 0.8
    R = exp3(angle * axis) @ exp3(np.array([np.pi, 0.0, 0.0]))  # world-frame rotation about a fixed axis
    return RefSample(p, pd, pdd, R, rate * axis, accel * axis)


@pytest.mark.parametrize("task", ["xyz", "pose"])
def test_error_derivatives_match_finite_differences(task: str) -> None:
    robot = Robot.from_example("panda", task=task)  # type: ignore[arg-type]
    rng = np.random.default_rng(1)
    v0, a = rng.normal(size=7) * 0.5, rng.normal(size=7)
    q_of = lambda t: robot.integrate(PANDA_READY, v0 * t + 0.5 * a * t**2)  # noqa: E731
    v_of = lambda t: v0 + a * t  # noqa: E731  (revolute joints: the tangent is the plain difference)

    def error(t: float):  # type: ignore[no-untyped-def]
        return task_error(robot.terms(q_of(t), v_of(t)), moving_reference(t, task == "pose"))

    t, h = 0.3, 1e-5
    now, plus, minus = error(t), error(t + h), error(t - h)
    np.testing.assert_allclose((plus.e - minus.e) / (2 * h), now.edot, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose((plus.edot - minus.edot) / (2 * h), now.J @ a + now.bias, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose((plus.J - minus.J) / (2 * h), now.Jdot, rtol=1e-5, atol=1e-6)
