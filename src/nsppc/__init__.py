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
from .funnel import Funnel, FunnelSpec
from .nullspace import Decomposition, NullSpaceBasis, SingularityDamping
from .ppc import PPCController, PPCParams
from .protocol import Command, Controller, ControllerType, controller_type, controller_types, register_controller
from .reference import RefSample, Setpoints, Trajectory
from .replay import ReplayError, export_html
from .robot import Robot, Terms

__all__ = [
    "Command",
    "ConfigError",
    "Controller",
    "ControllerError",
    "ControllerType",
    "Decomposition",
    "Funnel",
    "FunnelError",
    "FunnelSpec",
    "NsppcError",
    "NullSpaceBasis",
    "PPCController",
    "PPCParams",
    "RefSample",
    "ReplayError",
    "Robot",
    "RobotModelError",
    "Setpoints",
    "SimulationDiverged",
    "SimulationError",
    "SingularityDamping",
    "Terms",
    "Trajectory",
    "URDFError",
    "controller_type",
    "controller_types",
    "export_html",
    "register_controller",
]
