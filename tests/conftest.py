from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nsppc import Robot

ROOT = Path(__file__).resolve().parents[1]
PLANAR_URDF = ROOT / "urdf" / "planar3" / "planar3.urdf"
PANDA_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
#: A small valid experiment config on the planar arm, for tests that change one key of it (copy before changing).
PLANAR_CONFIG: dict[str, Any] = {
    "robot": {
        "urdf": str(PLANAR_URDF),
        "ee_frame": "ee",
        "task": "xy",
        "x0": [0.4, 2.0],
        "q_guess": [0.5, 1.3, 1.3],
        "gravity": [0.0, -9.81, 0.0],
    },
    "controller": {"type": "ppc"},
    "reference": {"setpoints": [[0.3, 2.1]], "move_time": 1.0, "hold_time": 0.5},
}


@pytest.fixture(scope="session")
def planar() -> Robot:
    return Robot.from_urdf(PLANAR_URDF, "ee", "xy", gravity=[0.0, -9.81, 0.0])


@pytest.fixture(scope="session")
def panda() -> Robot:
    return Robot.from_example("panda", task="xyz")


@pytest.fixture(scope="session")
def panda_pose() -> Robot:
    return Robot.from_example("panda", task="pose")
