"""Viscous damping and Coulomb friction in the plant's joints, which the controller's model does not have.

The torque a joint loses at velocity ``q̇_i`` is

    τ_loss,i = −D_i q̇_i − F_i sat(q̇_i / v_ε,i),    sat(x) = max(−1, min(1, x)),

``D`` [N m s/rad] the viscous damping and ``F`` [N m] the Coulomb friction. While a joint slides faster than
``v_ε`` the friction is ``F`` against the motion; below it, it grows linearly: a stuck joint creeps at
``|q̇| = v_ε |τ| / F`` under a torque ``|τ| < F`` instead of holding exactly. This is how MuJoCo's ``frictionloss``
acts too (a soft constraint whose force is bounded by ``F``), which is what the MuJoCo engine uses
(:mod:`nsppc.sim.mujoco_model`); ``tests/test_joint_losses.py`` checks that the engines agree. The width is
the narrowest the explicit integrator holds: ``v_ε,i = 4 h F_i / M_ii(q_neutral)`` (``h`` the physics step), so
that the friction's slope ``F_i / v_ε,i`` times ``h / M_ii`` is 1/4, inside the stability limit of Euler (2)
and RK4 (2.78) for the joint alone; at least ``1e-4`` rad/s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from nsppc.errors import SimulationError

__all__ = ["MIN_SMOOTHING", "JointLosses"]

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
#: The smallest friction width ``v_ε`` [rad/s].
MIN_SMOOTHING = 1e-4
#: ``h F / (M_ii v_ε)``: the friction slope's share of the explicit stability limit.
_SLOPE = 0.25


@dataclass(frozen=True)
class JointLosses:
    """The damping and friction of a plant's joints (see the module's docstring).

    Attributes:
        damping: ``D`` per joint ``(nv,)`` [N m s/rad].
        friction: ``F`` per joint ``(nv,)`` [N m].
    """

    damping: FloatArray
    friction: FloatArray

    def check(self, nv: int) -> JointLosses:
        """These losses, checked for ``nv`` joints.

        Raises:
            SimulationError: Not one finite value >= 0 per joint.
        """
        for name in ("damping", "friction"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != (nv,) or not np.all(np.isfinite(values) & (values >= 0.0)):
                raise SimulationError(f"joint {name} must be {nv} finite values >= 0, got {values.tolist()}")
        return self

    def smoothing(self, model: pin.Model, h: float) -> FloatArray:
        """The friction width ``v_ε`` per joint for the physics step ``h`` [s] ``(nv,)`` [rad/s]."""
        M = pin.crba(model, model.createData(), pin.neutral(model))
        return np.maximum(MIN_SMOOTHING, h * np.asarray(self.friction, dtype=float) / (_SLOPE * np.diag(M)))

    def torque_function(self, model: pin.Model, h: float) -> Callable[[FloatArray], FloatArray]:
        """``q̇ -> τ_loss`` [N m] (a new array each call) for ``model`` at the physics step ``h`` [s]."""
        damping, friction = np.array(self.damping, dtype=float), np.array(self.friction, dtype=float)
        smoothing = self.smoothing(model, h)

        def torque(v: FloatArray) -> FloatArray:
            return -damping * v - friction * np.clip(v / smoothing, -1.0, 1.0)

        return torque
