"""Disturbance observers: the paper's adaptive law (eq. 31) and the generalized-momentum observer.

Both estimate ``τ_d`` in the paper's convention ``M q̈ + C q̇ + g + τ_d = τ`` (eq. 1). The controller uses only the
estimate's effect on the task, ``J M⁻¹ τ̂`` (eq. 26 corrected), so the null-space part of the disturbance is left
to the null-space spring: the body stays compliant.
"""

from __future__ import annotations

from typing import Any, Literal, Protocol

import numpy as np

from .robot import Terms

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
ObserverName = Literal["adaptive", "momentum", "none"]
OBSERVERS: tuple[str, ...] = ("adaptive", "momentum", "none")


class DisturbanceObserver(Protocol):
    """An estimator of the disturbance torque ``τ_d``."""

    @property
    def estimate(self) -> FloatArray:
        """The current estimate ``τ̂_d`` ``(n,)`` [N m]."""

    def reset(self, terms: Terms) -> None:
        """Start from the measured state's terms with a zero estimate."""

    def update(self, dt: float, terms: Terms, Jsharp: FloatArray, z: FloatArray, tau: FloatArray) -> None:
        """Advance the estimate by ``dt`` [s].

        Args:
            dt: Time since the previous update [s] (0 at the first step).
            terms: Terms of the current measured state.
            Jsharp: ``J#`` of the current state ``(n, m)``.
            z: Current residual task velocity ``(m,)``.
            tau: Torque applied since the previous update ``(n,)`` [N m].
        """

    def undo(self) -> None:
        """Take the last update back when the torque computed with it had to be clipped (anti-windup)."""


class NoObserver:
    """No estimate: ``τ̂_d = 0``."""

    def __init__(self, n: int) -> None:
        self._zero = np.zeros(n)

    @property
    def estimate(self) -> FloatArray:
        """Always zero."""
        return self._zero

    def reset(self, terms: Terms) -> None:
        """Nothing to reset."""

    def update(self, dt: float, terms: Terms, Jsharp: FloatArray, z: FloatArray, tau: FloatArray) -> None:
        """Nothing to update."""

    def undo(self) -> None:
        """Nothing to undo."""


class AdaptiveObserver:
    """The adaptive law ``dτ̂/dt = −Γ⁻¹ J# z`` (eq. 31), integrated with explicit Euler.

    With ``τ̃ = τ̂ − τ_d`` it cancels the cross term ``zᵀ J#ᵀ τ̃`` of the task Lyapunov function
    ``½ zᵀ Mx z + ½ τ̃ᵀ Γ τ̃`` for a constant ``τ_d``. It only learns the part of ``τ_d`` that reaches the task.

    Anti-windup (conditional integration): when the torque computed with the new estimate is clipped, the
    controller calls :meth:`undo`, so that no step whose torque saturates is learned from. Under saturation ``z``
    grows because the actuators cannot follow, not because of a disturbance.

    Args:
        Gamma_inv: ``Γ⁻¹`` ``(n, n)``, symmetric positive definite [N m / rad].
    """

    def __init__(self, Gamma_inv: FloatArray) -> None:
        self.Gamma_inv = Gamma_inv
        self._tau_hat = np.zeros(Gamma_inv.shape[0])
        self._before = self._tau_hat

    @property
    def estimate(self) -> FloatArray:
        """``τ̂_d`` [N m]."""
        return self._tau_hat

    def reset(self, terms: Terms) -> None:
        """Zero the estimate."""
        self._tau_hat = np.zeros_like(self._tau_hat)
        self._before = self._tau_hat

    def update(self, dt: float, terms: Terms, Jsharp: FloatArray, z: FloatArray, tau: FloatArray) -> None:
        """One Euler step of eq. (31) with the current ``J# z``."""
        self._before = self._tau_hat
        self._tau_hat = self._tau_hat - dt * (self.Gamma_inv @ (Jsharp @ z))

    def undo(self) -> None:
        """Take the last update back (its step's torque was clipped)."""
        self._tau_hat = self._before


class MomentumObserver:
    """The generalized-momentum observer (residual-based external-torque estimator).

    With ``p = M q̇``, the dynamics give ``ṗ = τ + Cᵀ q̇ − g − τ_d``. The residual
    ``r = K_O (p − p(0) − ∫ (τ + Cᵀ q̇ − g + r) ds)`` obeys ``ṙ = K_O (−τ_d − r)``: a first-order filter of the
    external torque ``−τ_d`` with rate ``K_O``, needing no acceleration. The estimate is ``τ̂_d = −r``.

    Args:
        gain: Observer rate ``K_O`` [1/s] (time constant ``1/K_O``).
        n: Number of joints.
    """

    def __init__(self, gain: float, n: int) -> None:
        self.gain = gain
        self._r = np.zeros(n)
        self._integral = np.zeros(n)
        self._p0 = np.zeros(n)
        self._drift = np.zeros(n)

    @property
    def estimate(self) -> FloatArray:
        """``τ̂_d = −r`` [N m]."""
        return -self._r

    def reset(self, terms: Terms) -> None:
        """Start from the momentum of the measured state with a zero residual."""
        self._p0 = terms.M @ terms.v
        self._r = np.zeros_like(self._r)
        self._integral = np.zeros_like(self._integral)
        self._drift = terms.C.T @ terms.v - terms.g

    def undo(self) -> None:
        """Nothing to undo: the residual integrates the torque actually applied, clipped or not."""

    def update(self, dt: float, terms: Terms, Jsharp: FloatArray, z: FloatArray, tau: FloatArray) -> None:
        """Integrate the momentum balance over the last period (explicit Euler) and update the residual.

        ``tau`` is the applied (clipped) torque, so saturation needs no special care here.
        """
        self._integral = self._integral + dt * (tau + self._drift + self._r)
        self._r = self.gain * (terms.M @ terms.v - self._p0 - self._integral)
        self._drift = terms.C.T @ terms.v - terms.g
