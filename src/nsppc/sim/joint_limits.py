"""Joint position limits in the simulator: the margin of every logged row, and hard stops (``enforce``).

A :class:`~nsppc.sim.simulator.Simulator` knows the plant's limits (:attr:`nsppc.model.robot.Robot.joint_limits`)
in one of two modes (``simulation.joint_limits``):

* ``report`` (the default): the physics is untouched; the log gets the margin of each row to the limits,
  ``diagnostics["joint_limit_margin"]`` ``(K, nv)`` [rad or m] (:meth:`nsppc.model.limits.JointLimits.margin`:
  negative beyond a limit, ``inf`` for a joint without limits), and the metrics count the rows beyond one.
* ``enforce``: the same log, and after every physics step (each of the ``dt / physics_dt`` steps of a control
  period) each coordinate beyond a limit is put back on it and the component of its velocity that points further
  out is set to zero: an inelastic hard stop. ``meta["joint_limit_stops"]`` counts the physics steps at which
  some coordinate was stopped. It is the same code on both engines: the period is run as its physics steps, one
  call of the engine's one-step period each, on the state arrays the engines share (a MuJoCo plant has no limits
  of its own, :mod:`nsppc.sim.mujoco_model`). Without a stop the state is bit for bit that of ``report``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np

from nsppc.errors import SimulationError
from nsppc.model.limits import JointLimits
from nsppc.sim.integrators import Period, Physics
from nsppc.sim.simlog import SimLog

if TYPE_CHECKING:
    import pinocchio as pin

    from nsppc.sim.mujoco_plant import MujocoPhysics

__all__ = ["JOINT_LIMIT_MODES", "MARGIN_KEY", "HardStops", "JointLimitMode", "StoppedPhysics", "check_joint_limits"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
JointLimitMode = Literal["report", "enforce"]
JOINT_LIMIT_MODES: tuple[str, ...] = get_args(JointLimitMode)
#: The log's diagnostic with the margin of each row to the joint limits ``(K, nv)`` [rad or m].
MARGIN_KEY = "joint_limit_margin"


def check_joint_limits(mode: object) -> JointLimitMode:
    """``mode`` if it is ``"report"`` or ``"enforce"``.

    Raises:
        SimulationError: Another value; the message lists the choices.
    """
    if mode not in JOINT_LIMIT_MODES:
        raise SimulationError(f"unknown joint_limits {mode!r}; choose one of {', '.join(JOINT_LIMIT_MODES)}")
    return mode  # type: ignore[return-value]


class HardStops:
    """The joint limits of a plant in one mode: the hard stops of ``enforce``, their count, and the log's margin.

    Attributes:
        limits: The plant's limits.
        mode: ``"report"`` or ``"enforce"``.
        counts: Per coordinate, the physics steps at which it was stopped since :meth:`reset` ``(nv,)``.
    """

    def __init__(self, limits: JointLimits, mode: JointLimitMode) -> None:
        self.limits = limits
        self.mode: JointLimitMode = check_joint_limits(mode)
        self.counts = np.zeros(limits.nv, dtype=np.int64)
        self._steps = 0
        self._coordinates = np.flatnonzero(limits.limited)
        self._rows = limits.q_index[self._coordinates]
        self._lower = limits.lower[self._coordinates]
        self._upper = limits.upper[self._coordinates]

    @property
    def active(self) -> bool:
        """Whether the physics is stopped at the limits (``enforce`` and some coordinate has a limit)."""
        return self.mode == "enforce" and len(self._coordinates) > 0

    def reset(self) -> None:
        """Zero the counts (at the start of a run)."""
        self.counts[:] = 0
        self._steps = 0

    def apply(self, q: FloatArray, v: FloatArray) -> bool:
        """Stop the coordinates of ``(q, v)`` that are beyond a limit, in place; whether any was.

        A coordinate below ``lower`` is set to ``lower`` and a negative velocity of it to 0; above ``upper``
        likewise. NaN stays NaN (the run's divergence check sees it).
        """
        values = q[self._rows]
        low, high = values < self._lower, values > self._upper
        if not (low.any() or high.any()):
            return False
        beyond = low | high
        q[self._rows] = np.where(low, self._lower, np.where(high, self._upper, values))
        speeds = v[self._coordinates]
        v[self._coordinates] = np.where((low & (speeds < 0)) | (high & (speeds > 0)), 0.0, speeds)
        self.counts[self._coordinates[beyond]] += 1
        self._steps += 1
        return True

    def bind(
        self, make: Callable[[int], Physics | MujocoPhysics], substeps: int
    ) -> Physics | MujocoPhysics | StoppedPhysics:
        """The physics of a control period: ``make(substeps)`` itself unless :attr:`active`, else stopped.

        Args:
            make: Builds the engine's physics for a given number of physics steps per period.
            substeps: Physics steps per control period.
        """
        if not self.active:
            return make(substeps)
        return StoppedPhysics(make(1), make(1), self, substeps)

    def annotate(self, log: SimLog) -> SimLog:
        """``log`` with the margin of each row to the limits (:data:`MARGIN_KEY`) and, with enforce, the stops."""
        meta = {**log.meta, "joint_limits": self.mode}
        if self.mode == "enforce":
            meta["joint_limit_stops"] = int(self._steps)
        margin = self.limits.margin(log.q) if len(log) else np.zeros((0, self.limits.nv))
        return dataclasses.replace(log, diagnostics={**log.diagnostics, MARGIN_KEY: margin}, meta=meta)


class StoppedPhysics:
    """A control period run as its physics steps one at a time, each followed by the hard stops.

    Attributes:
        start_data: The first step's ``Data`` (the joint placements of the period's start state, for the log).
        period: The period function (:meth:`nsppc.sim.integrators.Physics.step`).
        stops: The hard stops.
    """

    def __init__(
        self, first: Physics | MujocoPhysics, rest: Physics | MujocoPhysics, stops: HardStops, substeps: int
    ) -> None:
        """Bind the period.

        Args:
            first: The engine's physics of one step, for the period's first step (its ``start_data`` is the log's).
            rest: Another one, for the other steps (its own ``Data``: the first one's keeps the start state).
            stops: The hard stops.
            substeps: Physics steps per control period.
        """
        self.start_data: pin.Data = first.start_data
        self.stops = stops
        self._first, self._rest = first, rest
        self.period: Period = self._period(first.period, rest.period, stops.apply, substeps, first.h)

    def acceleration(self, q: FloatArray, v: FloatArray, tau: FloatArray, t: float) -> FloatArray:
        """The engine's joint acceleration ``q̈`` at ``(q, v)`` under ``tau`` [N m] (a stop acts on the state)."""
        return self._first.acceleration(q, v, tau, t)

    @staticmethod
    def _period(first: Period, rest: Period, stop: Callable[[FloatArray, FloatArray], bool], substeps: int,
                h: float) -> Period:  # fmt: skip
        def period(q: FloatArray, v: FloatArray, tau: FloatArray, tau_net: FloatArray | None, t: float,
                   q_out: FloatArray, v_out: FloatArray) -> int:  # fmt: skip
            status = first(q, v, tau, tau_net, t, q_out, v_out)
            stop(q_out, v_out)
            for i in range(1, substeps):
                status = rest(q_out, v_out, tau, None, t + i * h, q_out, v_out)
                stop(q_out, v_out)
            return status

        return period
