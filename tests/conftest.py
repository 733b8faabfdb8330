from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nsppc import Robot

ROOT = Path(__file__).resolve().parents[1]
PLANAR_URDF = ROOT / "urdf" / "planar3" / "planar3.urdf"
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope="session")
def planar() -> Robot:
    return Robot.from_urdf(PLANAR_URDF, "ee", "xy", gravity=[0.0, -9.81, 0.0])


@pytest.fixture(scope="session")
def panda() -> Robot:
    return Robot.from_example("panda", task="xyz")


@pytest.fixture(scope="session")
def panda_pose() -> Robot:
    return Robot.from_example("panda", task="pose")
