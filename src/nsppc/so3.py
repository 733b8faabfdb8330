"""Rotations: the exponential and logarithm maps of SO(3) and the inverse left Jacobian.

The orientation error of the pose task is ``φ = log(R R_dᵀ)`` (world frame). With ``ω_e`` the world-frame angular
velocity of ``R R_dᵀ``, ``φ̇ = Jl⁻¹(φ) ω_e``; :func:`inv_left_jacobian_dot` gives ``d/dt Jl⁻¹(φ)`` for the
task's second derivative.

The maps are compiled kernels (``*_kernel``), called by the control step; the public functions are the same
kernels behind a conversion of their arguments to float arrays.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .linalg import kernel

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

_SMALL = 1e-6


@kernel
def hat_kernel(w: FloatArray) -> FloatArray:
    """The skew-symmetric matrix ``[w]``."""
    K = np.zeros((3, 3))
    K[0, 1], K[0, 2] = -w[2], w[1]
    K[1, 0], K[1, 2] = w[2], -w[0]
    K[2, 0], K[2, 1] = -w[1], w[0]
    return K


@kernel
def _mat3(A: FloatArray, B: FloatArray) -> FloatArray:
    """``A B`` for 3 × 3 matrices."""
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += A[i, k] * B[k, j]
            out[i, j] = s
    return out


@kernel
def exp3_kernel(phi: FloatArray) -> FloatArray:
    """``exp([φ])``."""
    theta = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    K = hat_kernel(phi)
    KK = _mat3(K, K)
    if theta < _SMALL:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta**2
    R = np.eye(3)
    for i in range(3):
        for j in range(3):
            R[i, j] += a * K[i, j] + b * KK[i, j]
    return R


@kernel
def log3_kernel(R: FloatArray) -> FloatArray:
    """Rotation vector ``φ`` with ``exp([φ]) = R``, ``‖φ‖ <= π``."""
    cos_theta = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0))
    theta = math.acos(cos_theta)
    axis_times_sin = np.empty(3)
    axis_times_sin[0] = 0.5 * (R[2, 1] - R[1, 2])
    axis_times_sin[1] = 0.5 * (R[0, 2] - R[2, 0])
    axis_times_sin[2] = 0.5 * (R[1, 0] - R[0, 1])
    if theta < _SMALL:
        return axis_times_sin  # sin θ ≈ θ
    if math.pi - theta < 1e-4:
        # Near π the skew part vanishes; take the axis from the symmetric part.
        k = 0
        for i in range(1, 3):
            if R[i, i] > R[k, k]:
                k = i
        axis = np.empty(3)
        for i in range(3):
            axis[i] = 0.5 * (R[i, k] + (1.0 if i == k else 0.0))
        axis /= math.sqrt(max(axis[k], 1e-300))
        if axis[0] * axis_times_sin[0] + axis[1] * axis_times_sin[1] + axis[2] * axis_times_sin[2] < 0.0:
            axis = -axis
        return theta * axis / math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    return theta / math.sin(theta) * axis_times_sin


@kernel
def _coefficient(theta: float) -> tuple[float, float]:
    """``c(θ) = 1/θ² − (1 + cos θ)/(2 θ sin θ)`` and ``c'(θ)/θ``, with series near zero."""
    if theta < 1e-3:
        return 1.0 / 12.0 + theta**2 / 720.0, 1.0 / 360.0 + theta**2 / 7560.0
    s, co = math.sin(theta), math.cos(theta)
    c = 1.0 / theta**2 - (1.0 + co) / (2.0 * theta * s)
    # d/dθ of (1+cosθ)/(2θ sinθ) = [−sinθ·θ sinθ − (1+cosθ)(sinθ + θ cosθ)] / (2 θ² sin²θ)
    d_second = (-theta * s * s - (1.0 + co) * (s + theta * co)) / (2.0 * theta**2 * s * s)
    dc = -2.0 / theta**3 - d_second
    return c, dc / theta


@kernel
def inv_left_jacobian_kernel(phi: FloatArray) -> FloatArray:
    """``Jl⁻¹(φ) = I − ½[φ] + c(θ)[φ]²``."""
    theta = math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    c, _ = _coefficient(theta)
    K = hat_kernel(phi)
    KK = _mat3(K, K)
    A = np.eye(3)
    for i in range(3):
        for j in range(3):
            A[i, j] += -0.5 * K[i, j] + c * KK[i, j]
    return A


@kernel
def inv_left_jacobian_dot_kernel(phi: FloatArray, phi_dot: FloatArray) -> FloatArray:
    """``d/dt Jl⁻¹(φ)`` along ``φ̇``."""
    theta = math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    c, dc_over_theta = _coefficient(theta)
    K, Kd = hat_kernel(phi), hat_kernel(phi_dot)
    KK, KdK, KKd = _mat3(K, K), _mat3(Kd, K), _mat3(K, Kd)
    # θ̇ c'(θ) = (φᵀφ̇/θ) c'(θ) = (φᵀφ̇) c'(θ)/θ
    rate = (phi[0] * phi_dot[0] + phi[1] * phi_dot[1] + phi[2] * phi_dot[2]) * dc_over_theta
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = -0.5 * Kd[i, j] + rate * KK[i, j] + c * (KdK[i, j] + KKd[i, j])
    return out


def _vector(value: FloatArray) -> FloatArray:
    return np.ascontiguousarray(value, dtype=np.float64)


def hat(w: FloatArray) -> FloatArray:
    """The skew-symmetric matrix ``[w]`` with ``[w] u = w × u``."""
    return hat_kernel(_vector(w))


def exp3(phi: FloatArray) -> FloatArray:
    """Rotation matrix ``exp([φ])`` of a rotation vector ``φ`` [rad]."""
    return exp3_kernel(_vector(phi))


def log3(R: FloatArray) -> FloatArray:
    """Rotation vector ``φ`` [rad] with ``exp([φ]) = R``, ``‖φ‖ <= π``."""
    return log3_kernel(_vector(R))


def inv_left_jacobian(phi: FloatArray) -> FloatArray:
    """``Jl⁻¹(φ) = I − ½[φ] + c(θ)[φ]²``, mapping the world angular velocity to ``φ̇``."""
    return inv_left_jacobian_kernel(_vector(phi))


def inv_left_jacobian_dot(phi: FloatArray, phi_dot: FloatArray) -> FloatArray:
    """Time derivative of :func:`inv_left_jacobian` along ``φ̇``."""
    return inv_left_jacobian_dot_kernel(_vector(phi), _vector(phi_dot))
