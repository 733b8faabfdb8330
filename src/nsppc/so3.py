"""Rotations: the exponential and logarithm maps of SO(3) and the inverse left Jacobian, in plain NumPy.

The orientation error of the pose task is ``φ = log(R R_dᵀ)`` (world frame). With ``ω_e`` the world-frame angular
velocity of ``R R_dᵀ``, ``φ̇ = Jl⁻¹(φ) ω_e``; :func:`inv_left_jacobian_dot` gives ``d/dt Jl⁻¹(φ)`` for the
task's second derivative.
"""

from __future__ import annotations

from typing import Any

import numpy as np

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

_SMALL = 1e-6


def hat(w: FloatArray) -> FloatArray:
    """The skew-symmetric matrix ``[w]`` with ``[w] u = w × u``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp3(phi: FloatArray) -> FloatArray:
    """Rotation matrix ``exp([φ])`` of a rotation vector ``φ`` [rad]."""
    theta = float(np.linalg.norm(phi))
    K = hat(phi)
    if theta < _SMALL:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * K @ K


def log3(R: FloatArray) -> FloatArray:
    """Rotation vector ``φ`` [rad] with ``exp([φ]) = R``, ``‖φ‖ <= π``."""
    cos_theta = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    theta = float(np.arccos(cos_theta))
    axis_times_sin = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < _SMALL:
        return axis_times_sin  # sin θ ≈ θ
    if np.pi - theta < 1e-4:
        # Near π the skew part vanishes; take the axis from the symmetric part.
        B = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / np.sqrt(max(B[k, k], 1e-300))
        if axis @ axis_times_sin < 0:
            axis = -axis
        return theta * axis / np.linalg.norm(axis)
    return theta / np.sin(theta) * axis_times_sin


def _coefficient(theta: float) -> tuple[float, float]:
    """``c(θ) = 1/θ² − (1 + cos θ)/(2 θ sin θ)`` and ``c'(θ)/θ``, with series near zero."""
    if theta < 1e-3:
        c = 1.0 / 12.0 + theta**2 / 720.0
        dc_over_theta = 1.0 / 360.0 + theta**2 / 7560.0
        return c, dc_over_theta
    s, co = np.sin(theta), np.cos(theta)
    c = 1.0 / theta**2 - (1.0 + co) / (2.0 * theta * s)
    # d/dθ of (1+cosθ)/(2θ sinθ) = [−sinθ·θ sinθ − (1+cosθ)(sinθ + θ cosθ)] / (2 θ² sin²θ)
    d_second = (-theta * s * s - (1.0 + co) * (s + theta * co)) / (2.0 * theta**2 * s * s)
    dc = -2.0 / theta**3 - d_second
    return float(c), float(dc / theta)


def inv_left_jacobian(phi: FloatArray) -> FloatArray:
    """``Jl⁻¹(φ) = I − ½[φ] + c(θ)[φ]²``, mapping the world angular velocity to ``φ̇``."""
    theta = float(np.linalg.norm(phi))
    c, _ = _coefficient(theta)
    K = hat(phi)
    return np.eye(3) - 0.5 * K + c * K @ K


def inv_left_jacobian_dot(phi: FloatArray, phi_dot: FloatArray) -> FloatArray:
    """Time derivative of :func:`inv_left_jacobian` along ``φ̇``."""
    theta = float(np.linalg.norm(phi))
    c, dc_over_theta = _coefficient(theta)
    K, Kd = hat(phi), hat(phi_dot)
    # θ̇ c'(θ) = (φᵀφ̇/θ) c'(θ) = (φᵀφ̇) c'(θ)/θ
    return -0.5 * Kd + (float(phi @ phi_dot) * dc_over_theta) * K @ K + c * (Kd @ K + K @ Kd)
