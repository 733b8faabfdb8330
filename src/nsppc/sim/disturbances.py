"""Time-windowed disturbances acting on a simulated arm.

Two kinds, which compose (a simulator takes any number of them, and their effects add):

- :class:`JointTorque`: a disturbance torque ``τ_d`` straight in the paper's convention
  ``M q̈ + C q̇ + g + τ_d = τ`` (it *subtracts* from the applied torque);
- :class:`PointForce`: a physical force (and torque) fixed in the world, applied at a point fixed on a link.
  It enters the dynamics through Pinocchio's external forces, and is equivalent to ``τ_d = −J_pᵀF − J_ωᵀN``.

Each has a time profile, :class:`~nsppc.sim.windows.Window` (one interval) or :class:`~nsppc.sim.windows.Windows`
(several, for example "during the holds"), giving a scale in ``[0, 1]`` with optional smooth ramps (defined in
:mod:`nsppc.sim.windows`, and importable from here).

The dataclasses do not know the robot: :func:`bind_disturbances` checks them against one (link names, vector
lengths) and gives a :class:`BoundDisturbances` that evaluates them quickly during a simulation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from nsppc.errors import SimulationError, list_choices
from nsppc.sim.forces import BoundForce, PointForceTerms
from nsppc.sim.windows import Profile, Window, Windows

if TYPE_CHECKING:
    from nsppc.model.robot import Robot

__all__ = [
    "BoundDisturbances",
    "Disturbance",
    "JointTorque",
    "PointForce",
    "Profile",
    "Window",
    "Windows",
    "bind_disturbances",
]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
#: The default profile: acts at all times from t = 0.
_ALWAYS = Window()


def _vector(value: object, owner: str, name: str, size: int | None, unit: str) -> FloatArray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(f"{owner}: {name} must be a vector of numbers [{unit}], got {value!r}") from None
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        expected = f"{size} entries" if size is not None else "a one-dimensional vector"
        raise SimulationError(f"{owner}: {name} must have {expected} [{unit}], got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise SimulationError(f"{owner}: {name} must be finite [{unit}], got {array.tolist()}")
    array.setflags(write=False)
    return array


def _check_window(window: object, owner: str) -> None:
    if not isinstance(window, Window | Windows):
        raise SimulationError(f"{owner}: window must be a Window or Windows, got {type(window).__name__}")


@dataclass(frozen=True, eq=False)
class JointTorque:
    """A disturbance torque on the joints, in the paper's sign: ``M q̈ + C q̇ + g + τ_d = τ``.

    A positive entry *opposes* a positive applied torque on that joint.

    Attributes:
        torque: ``τ_d`` at full scale, shape ``(nv,)`` [N m] (stored as a read-only float array).
        window: When it acts.
    """

    torque: FloatArray | Sequence[float]
    window: Profile = _ALWAYS

    def __post_init__(self) -> None:
        """Check the values that do not depend on the robot.

        Raises:
            SimulationError: The torque is not a finite vector, or the window is not a profile.
        """
        object.__setattr__(self, "torque", _vector(self.torque, "JointTorque", "torque", None, "N m"))
        _check_window(self.window, "JointTorque")


@dataclass(frozen=True, eq=False)
class PointForce:
    """A world-fixed force (and torque) applied at a point fixed on a link.

    It is a physical external force: it pushes the point along ``force``, so it is equivalent to the paper's
    disturbance ``τ_d = −J_pᵀ F − J_ωᵀ N`` with ``J_p`` the point's world-aligned linear Jacobian.

    Attributes:
        link: Name of the link (a body frame of the model, see ``Robot.link_names``).
        point: Where the force acts, in the link's frame, ``(3,)`` [m].
        force: Force in the world frame at full scale, ``(3,)`` [N].
        torque: Pure torque in the world frame at full scale, ``(3,)`` [N m].
        window: When it acts.
    """

    link: str
    point: FloatArray | Sequence[float]
    force: FloatArray | Sequence[float]
    torque: FloatArray | Sequence[float] = (0.0, 0.0, 0.0)
    window: Profile = _ALWAYS

    def __post_init__(self) -> None:
        """Check the values that do not depend on the robot.

        Raises:
            SimulationError: The link is not a string, a vector is not 3 finite numbers, or the window is
                not a profile.
        """
        if not isinstance(self.link, str) or not self.link:
            raise SimulationError(f"PointForce: link must be a link name, got {self.link!r}")
        object.__setattr__(self, "point", _vector(self.point, "PointForce", "point", 3, "m"))
        object.__setattr__(self, "force", _vector(self.force, "PointForce", "force", 3, "N"))
        object.__setattr__(self, "torque", _vector(self.torque, "PointForce", "torque", 3, "N m"))
        _check_window(self.window, "PointForce")


Disturbance = JointTorque | PointForce


class BoundDisturbances:
    """Disturbances checked against one robot model, ready to evaluate during a simulation.

    Build it with :func:`bind_disturbances`. It keeps no reference to a Pinocchio ``Data``: every method takes
    the one to use, so several simulators can share it.

    Attributes:
        disturbances: The disturbances, in the order given.
        nv: Number of joints of the model.
        njoints: Number of Pinocchio joints of the model (``nv`` plus the universe, for 1-DOF joints).
        has_forces: Whether any :class:`PointForce` is present (if not, no external forces are computed).
        active: Whether there is any disturbance at all.
    """

    def __init__(
        self,
        disturbances: tuple[Disturbance, ...],
        nv: int,
        njoints: int,
        torques: tuple[tuple[FloatArray, Profile], ...],
        forces: tuple[BoundForce, ...],
    ) -> None:
        self.disturbances = disturbances
        self.nv = nv
        self.njoints = njoints
        self._torques = torques
        self._forces = forces
        self.has_forces = bool(forces)
        self.active = bool(disturbances)
        self._zero_force = pin.Force.Zero()
        self._joints = sorted({force.joint for force in forces if force.joint > 0})
        self._steady = (math.nan, math.nan)  # [lo, hi) on which the kept joint torque holds; none yet
        self._joint_torque_time = math.nan  # never equal: nothing kept yet
        self._joint_torque = np.zeros(nv)

    def __len__(self) -> int:
        """Number of disturbances."""
        return len(self.disturbances)

    @property
    def forces(self) -> tuple[BoundForce, ...]:
        """The point forces, bound to the model's joints (for another engine, :mod:`nsppc.sim.mujoco_plant`)."""
        return self._forces

    def joint_torque(self, t: float) -> FloatArray:
        """Sum of the :class:`JointTorque` disturbances at time ``t`` [s], ``(nv,)`` [N m] (do not modify it).

        The value is kept with the time span on which it holds (``steady_span`` of the windows: between two
        edges of step windows, or on a plateau), and with its time: a run asks for it at every physics stage.
        """
        lo, hi = self._steady
        if lo <= t < hi or t == self._joint_torque_time:
            return self._joint_torque
        total = None
        lo, hi = -math.inf, math.inf
        for torque, window in self._torques:
            scale = window.scale(t)
            if scale != 0.0:
                total = scale * torque if total is None else total + scale * torque
            start, stop = window.steady_span(t)
            lo, hi = max(lo, start), min(hi, stop)
        self._steady = (lo, hi)
        self._joint_torque_time = t
        self._joint_torque = np.zeros(self.nv) if total is None else total
        return self._joint_torque

    def joint_torques(self, t: float, h: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`joint_torque` at ``t``, ``t + h/2`` and ``t + h`` [s]: the stage times of an RK4 step of ``h``.

        One call: while the value at ``t`` holds up to ``t + h`` the three are the same array (do not modify it).
        """
        at_start = self.joint_torque(t)
        lo, hi = self._steady
        if lo <= t and t + h < hi:
            return at_start, at_start, at_start
        return at_start, self.joint_torque(t + 0.5 * h), self.joint_torque(t + h)

    def local_wrenches(self, data: pin.Data, t: float) -> FloatArray | None:
        """The point forces as spatial forces in each joint's local frame, ``(njoints, 6)`` (linear, angular).

        Args:
            data: Pinocchio data whose joint placements ``oMi`` are those of the current ``q`` (after
                ``pin.forwardKinematics(model, data, q)``).
            t: Time [s].

        Returns:
            The summed wrench per joint (row 0 is the universe, always zero), or ``None`` when no force acts.
        """
        wrenches: FloatArray | None = None
        for force in self._forces:
            scale = force.window.scale(t)
            if scale == 0.0 or force.joint == 0:  # a force on a link fixed to the world does nothing
                continue
            if wrenches is None:
                wrenches = np.zeros((self.njoints, 6))
            rotation_t = np.asarray(data.oMi[force.joint].rotation).T
            linear = scale * (rotation_t @ force.force)
            angular = scale * (rotation_t @ force.torque) + np.cross(force.point, linear)
            wrenches[force.joint, :3] += linear
            wrenches[force.joint, 3:] += angular
        return wrenches

    def external_forces(self, data: pin.Data, t: float) -> list[pin.Force] | None:
        """The point forces as Pinocchio's ``fext`` list, for ``pin.aba(model, data, q, v, tau, fext)``.

        Args:
            data: Pinocchio data with the joint placements of the current ``q`` (``pin.forwardKinematics``).
            t: Time [s].

        Returns:
            One ``pin.Force`` per joint in the joint's local frame (index 0 the universe), or ``None`` when no
            force acts at ``t``.
        """
        wrenches = self.local_wrenches(data, t)
        if wrenches is None:
            return None
        fext = [self._zero_force] * self.njoints
        for joint in self._joints:
            fext[joint] = pin.Force(wrenches[joint, :3], wrenches[joint, 3:])
        return fext

    def terms(self, data: pin.Data, t: float) -> tuple[FloatArray, list[pin.Force] | None]:
        """The joint-torque disturbance and the external forces at time ``t``.

        Args:
            data: Pinocchio data with the joint placements of the current ``q`` (only read if there are point
                forces).
            t: Time [s].

        Returns:
            ``(tau_joint, fext)``: the summed :class:`JointTorque` disturbances ``(nv,)`` [N m], and the
            ``fext`` list of :meth:`external_forces` (``None`` when no force acts). The dynamics are then
            ``pin.aba(model, data, q, v, tau − tau_joint, fext)``.
        """
        tau_joint = self.joint_torque(t)
        fext = self.external_forces(data, t) if self.has_forces else None
        return tau_joint, fext

    def point_force_terms(self, model: pin.Model, data: pin.Data) -> PointForceTerms:
        """The point forces bound to one ``Data``, for evaluation at every physics stage (see :mod:`~nsppc.sim.forces`).

        Args:
            model: The Pinocchio model the disturbances were bound to.
            data: The ``Data`` whose joint placements the terms will read (they hold live views into it).
        """
        return PointForceTerms(self._forces, model, data)

    def equivalent_torque(self, model: pin.Model, data: pin.Data, q: FloatArray, t: float) -> FloatArray:
        """The total disturbance in the paper's convention, ``τ_d = τ_joint − Σ J_pᵀF − Σ J_ωᵀN`` [N m].

        Args:
            model: The Pinocchio model the disturbances were bound to.
            data: Its data (overwritten: joint placements and Jacobians at ``q``).
            q: Configuration ``(nq,)``.
            t: Time [s].

        Returns:
            ``τ_d``, shape ``(nv,)``: the joint torque that, subtracted from the applied torque, has the same
            effect as all the disturbances at ``(q, t)`` (a new array).
        """
        if not self.has_forces:
            return self.joint_torque(t).copy()
        return self.point_force_terms(model, data).equivalent_torque(q, self.joint_torque(t), t)


def bind_disturbances(disturbances: Sequence[Disturbance], robot: Robot) -> BoundDisturbances:
    """Check disturbances against a robot and prepare them for evaluation.

    Args:
        disturbances: :class:`JointTorque` and :class:`PointForce` objects, in any number.
        robot: The robot (its model's structure: joints, frames and their placements).

    Returns:
        The bound disturbances.

    Raises:
        SimulationError: An entry is not a disturbance, a :class:`JointTorque` has the wrong number of
            entries, or a :class:`PointForce` names a link the robot does not have (the message lists its
            links).
    """
    model = robot.model
    nv = int(model.nv)
    items = tuple(disturbances)
    torques: list[tuple[FloatArray, Profile]] = []
    forces: list[BoundForce] = []
    links = robot.link_names
    for index, disturbance in enumerate(items):
        if isinstance(disturbance, JointTorque):
            torque = np.asarray(disturbance.torque, dtype=float)
            if torque.shape != (nv,):
                raise SimulationError(
                    f"disturbance {index} (JointTorque): torque has {torque.shape[0]} entries but "
                    f"{robot.name} has {nv} joints"
                )
            torques.append((torque, disturbance.window))
        elif isinstance(disturbance, PointForce):
            if disturbance.link not in links:
                raise SimulationError(
                    f"disturbance {index} (PointForce): unknown link {disturbance.link!r} in {robot.name}; "
                    f"links: {list_choices(links, 40)}"
                )
            frame = model.frames[model.getFrameId(disturbance.link, pin.FrameType.BODY)]
            point_in_joint = np.asarray(frame.placement.act(np.asarray(disturbance.point, dtype=float)))
            forces.append(
                BoundForce(
                    joint=int(frame.parentJoint),
                    point=np.array(point_in_joint, dtype=float),
                    force=np.asarray(disturbance.force, dtype=float),
                    torque=np.asarray(disturbance.torque, dtype=float),
                    window=disturbance.window,
                )
            )
        else:
            raise SimulationError(
                f"disturbance {index} must be a JointTorque or PointForce, got {type(disturbance).__name__}"
            )
    return BoundDisturbances(items, nv, int(model.njoints), tuple(torques), tuple(forces))
