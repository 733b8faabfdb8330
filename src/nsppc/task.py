"""The task error of the end effector and its derivatives, in plain NumPy.

The controller works on the error ``e`` directly, with

    ``ė = J_e q̇ − (reference velocity terms)``,  ``ë = J_e q̈ + b``,

so that the same control law serves every task:

* position rows (``xy``, ``xyz`` and the first three rows of ``pose``): ``e = x − x_d``, ``J_e = J``,
  ``b = J̇ q̇ − ẍ_d``;
* orientation rows of ``pose``: ``e = φ = log(R R_dᵀ)`` (world frame). With ``R_e = R R_dᵀ`` and
  ``ω_e = ω − R_e ω_d`` its world angular velocity, ``φ̇ = A(φ) ω_e`` with ``A = Jl⁻¹(φ)``, so
  ``J_e = A J_ω`` and ``b = Ȧ ω_e + A (J̇_ω q̇ − [ω_e] R_e ω_d − R_e ω̇_d)``.

For position tasks this is exactly the paper's ``ẋ = J q̇`` (eq. 3) written for the error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ControllerError
from .reference import RefSample
from .robot import Terms
from .so3 import hat, inv_left_jacobian, inv_left_jacobian_dot, log3

FloatArray = np.ndarray[Any, np.dtype[np.float64]]


@dataclass(frozen=True, eq=False)
class TaskError:
    """Task error of one state against one reference sample.

    Attributes:
        e: Error ``(m,)`` [m, rad].
        edot: Its time derivative ``(m,)`` [m/s, rad/s].
        J: Error Jacobian ``J_e`` ``(m, n)``.
        Jdot: Time derivative of ``J_e`` ``(m, n)``.
        bias: ``b`` in ``ë = J_e q̈ + b`` ``(m,)``.
    """

    e: FloatArray
    edot: FloatArray
    J: FloatArray
    Jdot: FloatArray
    bias: FloatArray


def task_error(terms: Terms, ref: RefSample) -> TaskError:
    """The task error of ``terms`` against ``ref``.

    Args:
        terms: Dynamics terms of the measured state.
        ref: Desired motion at the same time; has a rotation exactly for the pose task.

    Returns:
        The error and its derivatives.

    Raises:
        ControllerError: The reference does not match the task's dimension.
    """
    k = len(terms.x)
    if ref.position.shape != (k,):
        raise ControllerError(f"reference position has shape {ref.position.shape}, the task needs ({k},)")
    Jp, Jpdot = terms.J[:k], terms.Jdot[:k]
    e_p = terms.x - ref.position
    edot_p = terms.xdot[:k] - ref.velocity
    bias_p = terms.Jdot_v[:k] - ref.acceleration
    if terms.J.shape[0] == k:
        return TaskError(e_p, edot_p, Jp, Jpdot, bias_p)
    if ref.rotation is None:
        raise ControllerError("the pose task needs a reference orientation")
    Jw, Jwdot = terms.J[k:], terms.Jdot[k:]
    R_e = terms.rotation @ ref.rotation.T
    phi = log3(R_e)
    w_e = terms.xdot[k:] - R_e @ ref.angular_velocity
    A = inv_left_jacobian(phi)
    phi_dot = A @ w_e
    A_dot = inv_left_jacobian_dot(phi, phi_dot)
    bias_r = A_dot @ w_e + A @ (
        terms.Jdot_v[k:] - hat(w_e) @ R_e @ ref.angular_velocity - R_e @ ref.angular_acceleration
    )
    return TaskError(
        np.concatenate([e_p, phi]),
        np.concatenate([edot_p, phi_dot]),
        np.vstack([Jp, A @ Jw]),
        np.vstack([Jpdot, A_dot @ Jw + A @ Jwdot]),
        np.concatenate([bias_p, bias_r]),
    )
