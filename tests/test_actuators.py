"""Torque limits: their checks and the saturation of a command."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nsppc.errors import SimulationError
from nsppc.model.robot import Robot
from nsppc.sim.actuators import check_torque_limits, saturate, saturate_kernel

PLANAR_URDF = Path(__file__).resolve().parents[1] / "urdf" / "planar3" / "planar3.urdf"


@pytest.fixture(scope="module")
def planar() -> Robot:
    return Robot.from_urdf(PLANAR_URDF, ee_frame="ee", task="xy")


def test_saturate_kernel_codes() -> None:
    limits, out = np.array([1.0, 2.0, math.inf]), np.empty(3)
    assert saturate_kernel(np.array([0.5, -1.0, 1e9]), limits, out) == 0
    np.testing.assert_array_equal(out, [0.5, -1.0, 1e9])
    assert saturate_kernel(np.array([3.0, -5.0, 0.0]), limits, out) == 1
    np.testing.assert_array_equal(out, [1.0, -2.0, 0.0])
    assert saturate_kernel(np.array([0.0, math.nan, 0.0]), limits, out) == -1
    assert saturate_kernel(np.array([0.0, 0.0, -math.inf]), limits, out) == -1


def test_saturate() -> None:
    tau = np.array([3.0, -5.0, 0.5])
    applied, clipped = saturate(tau, np.array([1.0, 10.0, 1.0]))
    assert clipped and np.array_equal(applied, [1.0, -5.0, 0.5])
    applied, clipped = saturate(tau, None)
    assert not clipped and np.array_equal(applied, tau) and applied is not tau
    applied, clipped = saturate(np.array([0.0, math.nan, 0.0]), np.ones(3))
    assert math.isnan(applied[1])


def test_check_torque_limits(planar: Robot) -> None:
    assert check_torque_limits(planar, None) == (None, "none")
    limits, name = check_torque_limits(planar, "urdf")
    assert name == "urdf" and np.array_equal(limits, planar.effort_limits)  # type: ignore[arg-type]
    limits, name = check_torque_limits(planar, [1.0, math.inf, 3])
    assert name == "custom" and np.array_equal(limits, [1.0, math.inf, 3.0])  # type: ignore[arg-type]
    for bad, match in (
        ("sdf", r"must be None, 'urdf' or 3 limits, got 'sdf'"),
        ([1.0, 2.0], r"must have 3 entries \(one per joint of planar3\) \[N m\], got shape \(2,\)"),
        ([1.0, 0.0, 1.0], r"must be positive \(inf for none\)"),
        ([1.0, math.nan, 1.0], r"must be positive"),
        ([[1.0], ["a"]], r"must be None, 'urdf' or 3 limits"),
    ):
        with pytest.raises(SimulationError, match=match):
            check_torque_limits(planar, bad)  # type: ignore[arg-type]
