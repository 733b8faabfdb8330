"""nsppc: null-space prescribed-performance control of redundant robot arms.

The end effector tracks a target inside a prescribed error funnel while the arm's body yields to pushes in the
null space of the task. Robots load from any URDF (or an example-robot-data name) into Pinocchio.
"""

from .errors import (
    ConfigError,
    ControllerError,
    FunnelError,
    NsppcError,
    RobotModelError,
    SimulationDiverged,
    SimulationError,
    URDFError,
)
from .protocol import Command, Controller, controller_factory, controller_types, register_controller
from .robot import Robot, Terms

__all__ = [
    "Command",
    "ConfigError",
    "Controller",
    "ControllerError",
    "FunnelError",
    "NsppcError",
    "Robot",
    "RobotModelError",
    "SimulationDiverged",
    "SimulationError",
    "Terms",
    "URDFError",
    "controller_factory",
    "controller_types",
    "register_controller",
]
